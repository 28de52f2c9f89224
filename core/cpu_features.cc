#include "core/cpu_features.h"

#include <cpuid.h>

#include <cstdlib>
#include <cstring>
#include <string>

#include "core/error.h"

namespace pbac::core {

std::string_view IsaName(Isa isa) {
  switch (isa) {
    case Isa::kScalar: return "scalar";
    case Isa::kAvx2Fma: return "avx2+fma";
  }
  return "unknown";
}

bool CpuSupports(Isa isa) {
  switch (isa) {
    case Isa::kScalar: return true;
    case Isa::kAvx2Fma:
      __builtin_cpu_init();
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }
  return false;
}

namespace {

Isa DetectIsa() {
  Isa best = CpuSupports(Isa::kAvx2Fma) ? Isa::kAvx2Fma : Isa::kScalar;
  if (const char* cap = std::getenv("PBAC_ISA")) {
    if (std::strcmp(cap, "scalar") == 0) return Isa::kScalar;
    if (std::strcmp(cap, "avx2") != 0) {
      Fail(ErrorKind::kUsage, "PBAC_ISA={}: expected 'scalar' or 'avx2'", cap);
    }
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
