// CPU feature detection, done once per process.
//
//   if (core::ActiveIsa() == core::Isa::kAvx2Fma) { ... use the AVX2 variant ... }
//
// ActiveIsa() is the best instruction set this CPU supports among those the binary was built with,
// capped by the PBAC_ISA environment variable ("scalar" or "avx2"; read once, at first call).
// Hot translation units are compiled per file with -mavx2 -mfma and reached only when ActiveIsa()
// says so, so the same binary runs on any x86-64.
#pragma once

#include <string_view>

namespace pbac::core {

enum class Isa { kScalar = 0, kAvx2Fma = 1 };

std::string_view IsaName(Isa isa);
// True when the CPU (not the build) supports the ISA.
bool CpuSupports(Isa isa);
// The ISA dispatch uses: detected once, thread-safe.
Isa ActiveIsa();
// The CPU's brand string, e.g. "AMD EPYC 7551 32-Core Processor" (for run metadata).
std::string_view CpuModelName();

}  // namespace pbac::core
