// core/cpu_features.h: ISA detection, the PBAC_ISA cap, the CPU brand string.
#include "core/cpu_features.h"

#include <cstdlib>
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
  EXPECT_EQ(IsaName(static_cast<Isa>(42)), "unknown");
}

TEST(CpuFeatures, ScalarAlwaysSupported) {
  EXPECT_TRUE(CpuSupports(Isa::kScalar));
  EXPECT_FALSE(CpuSupports(static_cast<Isa>(42)));
  EXPECT_EQ(CpuSupports(Isa::kAvx2Fma), CpuSupports(Isa::kAvx2Fma));  // stable
}

TEST(CpuFeatures, ActiveIsaConsistentWithCpuSupports) {
  const Isa active = ActiveIsa();
  EXPECT_TRUE(CpuSupports(active)) << IsaName(active);
  EXPECT_EQ(ActiveIsa(), active);  // detected once
  const char* cap = std::getenv("PBAC_ISA");
  if (cap != nullptr && std::string_view(cap) == "scalar") {
    EXPECT_EQ(active, Isa::kScalar);
  } else {
    // Uncapped (or capped at avx2): the best the CPU supports.
    EXPECT_EQ(active, CpuSupports(Isa::kAvx2Fma) ? Isa::kAvx2Fma : Isa::kScalar);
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
  const int best = CpuSupports(Isa::kAvx2Fma) ? 1 : 0;
  EXPECT_EXIT(std::_Exit(ChildActiveIsa("scalar")), ::testing::ExitedWithCode(0), "");
  EXPECT_EXIT(std::_Exit(ChildActiveIsa("avx2")), ::testing::ExitedWithCode(best), "");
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
