#include "core/cpu_features.h"

#include <cpuid.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>

#include "core/error.h"

namespace pbac::core {

std::string_view IsaName(Isa isa) {
  switch (isa) {
    case Isa::kScalar: return "scalar";
    case Isa::kAvx2Fma: return "avx2+fma";
    case Isa::kAvx512: return "avx512";
  }
  return "unknown";
}

bool CpuSupports(Isa isa) {
  switch (isa) {
    case Isa::kScalar: return true;
    case Isa::kAvx2Fma:
      __builtin_cpu_init();
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::kAvx512:
      // libgcc's checks include the OS's (XCR0) support for the ZMM state.
      return CpuSupports(Isa::kAvx2Fma) && __builtin_cpu_supports("avx512f") &&
             __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq") &&
             __builtin_cpu_supports("avx512vl");
  }
  return false;
}

namespace {

// The best ISA the binary has variants for (PBAC_ENABLE_AVX2 / PBAC_ENABLE_AVX512 at build time).
constexpr Isa kBestBuiltIsa =
#if defined(PBAC_HAVE_AVX512)
    Isa::kAvx512;
#elif defined(PBAC_HAVE_AVX2)
    Isa::kAvx2Fma;
#else
    Isa::kScalar;
#endif

// The best ISA this CPU supports, whatever the build and PBAC_ISA say.
Isa BestCpuIsa() {
  return CpuSupports(Isa::kAvx512)    ? Isa::kAvx512
         : CpuSupports(Isa::kAvx2Fma) ? Isa::kAvx2Fma
                                      : Isa::kScalar;
}

Isa DetectIsa() {
  Isa best = std::min(BestCpuIsa(), kBestBuiltIsa);
  if (const char* cap = std::getenv("PBAC_ISA")) {
    Isa requested;
    if (std::strcmp(cap, "scalar") == 0) {
      requested = Isa::kScalar;
    } else if (std::strcmp(cap, "avx2") == 0) {
      requested = Isa::kAvx2Fma;
    } else if (std::strcmp(cap, "avx512") == 0) {
      requested = Isa::kAvx512;
    } else {
      Fail(ErrorKind::kUsage, "PBAC_ISA={}: expected 'scalar', 'avx2' or 'avx512'", cap);
    }
    best = std::min(best, requested);
  }
  return best;
}

std::string ReadCpuModelName() {
  unsigned int regs[12] = {};
  unsigned int max_leaf = __get_cpuid_max(0x80000000u, nullptr);
  if (max_leaf < 0x80000004u) return "unknown x86-64";
  for (unsigned int i = 0; i < 3; ++i) {
    __get_cpuid(0x80000002u + i, &regs[4 * i], &regs[4 * i + 1], &regs[4 * i + 2],
                &regs[4 * i + 3]);
  }
  char text[49] = {};
  std::memcpy(text, regs, 48);
  std::string name(text);
  const auto first = name.find_first_not_of(' ');
  const auto last = name.find_last_not_of(' ');
  return first == std::string::npos ? "unknown x86-64" : name.substr(first, last - first + 1);
}

}  // namespace

Isa ActiveIsa() {
  static const Isa isa = DetectIsa();
  return isa;
}

std::string_view CpuModelName() {
  static const std::string name = ReadCpuModelName();
  return name;
}

}  // namespace pbac::core
