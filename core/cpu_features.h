// CPU feature detection, done once per process.
//
//   switch (core::ActiveIsa()) { case core::Isa::kAvx512: ... the AVX-512 variant ... }
//
// ActiveIsa() is the best instruction set this CPU supports among those the binary was built with,
// capped by the PBAC_ISA environment variable ("scalar", "avx2" or "avx512"; read once, at first
// call; a cap above what the CPU has changes nothing). The ISAs are ordered: each includes the
// ones before it. Hot translation units are compiled per file with that ISA's flags
// (cmake/PbacHelpers.cmake) and reached only when ActiveIsa() says so, so the same binary runs
// on any x86-64.
#pragma once

#include <string_view>

namespace pbac::core {

// kAvx512: AVX-512 F, BW, DQ and VL (every AVX-512 CPU since Skylake-SP and Zen 4), with AVX2+FMA.
enum class Isa { kScalar = 0, kAvx2Fma = 1, kAvx512 = 2 };

std::string_view IsaName(Isa isa);  // "scalar", "avx2+fma", "avx512"
// True when the CPU (not the build) supports the ISA.
bool CpuSupports(Isa isa);
// The ISA dispatch uses: detected once, thread-safe.
Isa ActiveIsa();
// The CPU's brand string, e.g. "AMD EPYC 7551 32-Core Processor" (for run metadata).
std::string_view CpuModelName();

}  // namespace pbac::core
