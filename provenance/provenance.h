// What produced a result: versions, compiler, build flags and the machine. Written into every
// run folder's config.json by `pbac train` and into every pbac-bench output as "machine". A leaf
// module (core, kernels and vecenv name their own versions and ISAs; nothing below depends on
// it), so that a benchmark records provenance without the trainer.
//
//   nlohmann::json machine = provenance::Collect(/*threads=*/2);
//
// Keys: pbac_version, compiler, build_type, build_flags, mujoco, gemm, tbb, cpu, isa, kernels
// ({family: ISA} from kernels/kernel_isas.h), hardware_threads (cores this process may use), threads (the pool's thread count),
// command_line (this process's, shell-quoted), git ({commit, dirty}: the source tree the binary
// was built from, dirty when tracked files differed from the commit; null outside a checkout).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace pbac::provenance {

nlohmann::json Collect(int threads);

// The pbac build a Collect() object names: its git commit, with " (dirty)" for a modified tree,
// or "an unrecorded build" (a provenance written before pbac recorded it, or not an object).
std::string BuildName(const nlohmann::json& provenance);

}  // namespace pbac::provenance
