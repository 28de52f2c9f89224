// core/cpu_features.h: ISA detection, the PBAC_ISA cap, the CPU brand string.
#include "core/cpu_features.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <initializer_list>
#include <iostream>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

#include "core/error.h"

namespace pbac::core {
namespace {

TEST(CpuFeatures, IsaNames) {
  EXPECT_EQ(IsaName(Isa::kScalar), "scalar");
  EXPECT_EQ(IsaName(Isa::kAvx2Fma), "avx2+fma");
  EXPECT_EQ(IsaName(Isa::kAvx512), "avx512");
  EXPECT_EQ(IsaName(static_cast<Isa>(42)), "unknown");
}

TEST(CpuFeatures, ScalarAlwaysSupported) {
  EXPECT_TRUE(CpuSupports(Isa::kScalar));
  EXPECT_FALSE(CpuSupports(static_cast<Isa>(42)));
  EXPECT_EQ(CpuSupports(Isa::kAvx2Fma), CpuSupports(Isa::kAvx2Fma));  // stable
}

// The kernel's view of the CPU (/proc/cpuinfo, which also drops what the OS does not enable),
// as an independent check of the cpuid/xgetbv detection.
bool CpuinfoHas(std::initializer_list<const char*> flags) {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("flags", 0) != 0) continue;
    std::string padded(1, ' ');
    padded.append(line, line.find(':') + 1).push_back(' ');
    for (const char* f : flags) {
      std::string word(1, ' ');
      word.append(f).push_back(' ');
      if (padded.find(word) == std::string::npos) return false;
    }
    return true;
  }
  return false;
}

TEST(CpuFeatures, SupportAgreesWithProcCpuinfo) {
  EXPECT_EQ(CpuSupports(Isa::kAvx2Fma), CpuinfoHas({"avx2", "fma"}));
  EXPECT_EQ(CpuSupports(Isa::kAvx512),
            CpuinfoHas({"avx2", "fma", "avx512f", "avx512bw", "avx512dq", "avx512vl"}));
}

// What an uncapped process picks: the best ISA of the CPU that the build has.
Isa BestBuilt() {
  Isa best = Isa::kScalar;
#ifdef PBAC_HAVE_AVX2
  if (CpuSupports(Isa::kAvx2Fma)) best = Isa::kAvx2Fma;
#endif
#ifdef PBAC_HAVE_AVX512
  if (CpuSupports(Isa::kAvx512)) best = Isa::kAvx512;
#endif
  return best;
}

TEST(CpuFeatures, ActiveIsaConsistentWithCpuSupports) {
  const Isa active = ActiveIsa();
  EXPECT_TRUE(CpuSupports(active)) << IsaName(active);
  EXPECT_EQ(ActiveIsa(), active);  // detected once
  const char* cap = std::getenv("PBAC_ISA");
  const std::string_view requested = cap == nullptr ? "" : cap;
  if (requested == "scalar") {
    EXPECT_EQ(active, Isa::kScalar);
  } else if (requested == "avx2") {
    EXPECT_EQ(active, std::min(BestBuilt(), Isa::kAvx2Fma));
  } else {
    EXPECT_EQ(active, BestBuilt());
  }
}

// PBAC_ISA is read once, at the first ActiveIsa() call, so each case runs in a fresh process.
// The "threadsafe" death-test style re-executes this binary for the one test, so the child's
// ActiveIsa() has not run yet when it sets the variable.
int ChildActiveIsa(const char* cap) {
  setenv("PBAC_ISA", cap, 1);
  try {
    return static_cast<int>(ActiveIsa());
  } catch (const Error& e) {
    return 100 + e.exit_code();
  }
}

TEST(CpuFeaturesDeathTest, IsaCapFromEnvironment) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const int best = static_cast<int>(BestBuilt());
  EXPECT_EXIT(std::_Exit(ChildActiveIsa("scalar")), ::testing::ExitedWithCode(0), "");
  EXPECT_EXIT(std::_Exit(ChildActiveIsa("avx2")), ::testing::ExitedWithCode(std::min(best, 1)),
              "");
  // A cap above what the CPU has changes nothing.
  EXPECT_EXIT(std::_Exit(ChildActiveIsa("avx512")), ::testing::ExitedWithCode(best), "");
  EXPECT_EXIT(std::_Exit(ChildActiveIsa("sse9")), ::testing::ExitedWithCode(102), "");
}

TEST(CpuFeatures, CpuModelName) {
  const std::string_view name = CpuModelName();
  EXPECT_FALSE(name.empty());
  EXPECT_NE(name.front(), ' ');
  EXPECT_NE(name.back(), ' ');
  EXPECT_EQ(name.find('\0'), std::string_view::npos);
  EXPECT_EQ(CpuModelName().data(), name.data());  // computed once, stable storage
  std::cout << "CPU: " << name << ", active ISA: " << IsaName(ActiveIsa()) << "\n";
}

}  // namespace
}  // namespace pbac::core
