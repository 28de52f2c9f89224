// What produced a result: versions, compiler, build flags and the machine. Written into every
// run folder's config.json by `pbac train` and into every pbac-bench output as "machine".
//
//   nlohmann::json machine = train::Provenance(/*threads=*/2);
//
// Keys: pbac_version, compiler, build_type, build_flags, mujoco, gemm, tbb, cpu, isa, kernels
// ({family: ISA} from kernels/kernel_isas.h), hardware_threads (cores this process may use), threads (the pool's thread count),
// command_line (this process's, shell-quoted), git ({commit, dirty}: the source tree the binary
// was built from, dirty when tracked files differed from the commit; null outside a checkout).
#pragma once

#include <nlohmann/json.hpp>

namespace pbac::train {

nlohmann::json Provenance(int threads);

}  // namespace pbac::train
