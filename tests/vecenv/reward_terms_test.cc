// dm_control tolerance() (§8) and the locomotion reward variants (§7).
#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "vecenv/reward_terms.h"

namespace pbac::vecenv {
namespace {

TEST(Tolerance, InsideBoundsIsOneInclusive) {
  EXPECT_EQ(Tolerance(0.0, -1, 1), 1.0);
  EXPECT_EQ(Tolerance(1.0, -1, 1), 1.0);
  EXPECT_EQ(Tolerance(-1.0, -1, 1), 1.0);
  EXPECT_EQ(Tolerance(1.0000001, -1, 1), 0.0);  // margin 0: an indicator
  EXPECT_EQ(Tolerance(0.0, 0, 0), 1.0);
}

TEST(Tolerance, EverySigmoidIsOneAtTheBoundAndValueAtMarginOneMarginAway) {
  const Sigmoid all[] = {Sigmoid::kGaussian, Sigmoid::kHyperbolic, Sigmoid::kLongTail,
                         Sigmoid::kReciprocal, Sigmoid::kCosine,   Sigmoid::kLinear,
                         Sigmoid::kQuadratic,  Sigmoid::kTanhSquared};
  for (Sigmoid s : all) {
    for (double v : {0.1, 0.5, 0.9}) {
      EXPECT_NEAR(Tolerance(2.0 + 1e-12, 0, 2, 3.0, s, v), 1.0, 1e-9);
      EXPECT_NEAR(Tolerance(5.0, 0, 2, 3.0, s, v), v, 1e-12) << static_cast<int>(s) << " " << v;
      EXPECT_NEAR(Tolerance(-3.0, 0, 2, 3.0, s, v), v, 1e-12) << static_cast<int>(s);
      // Monotone decreasing away from the bounds.
      EXPECT_GT(Tolerance(3.0, 0, 2, 3.0, s, v), Tolerance(4.0, 0, 2, 3.0, s, v));
    }
  }
}

TEST(Tolerance, ClosedFormsAtHalfAMargin) {  // d = 0.5, v = 0.1
  const double d = 0.5, v = 0.1;
  auto at = [&](Sigmoid s) { return Tolerance(1.0 + d * 2.0, -1, 1, 2.0, s, v); };
  EXPECT_NEAR(at(Sigmoid::kGaussian), std::pow(v, d * d), 1e-12);
  EXPECT_NEAR(at(Sigmoid::kHyperbolic), 1 / std::cosh(d * std::acosh(1 / v)), 1e-12);
  EXPECT_NEAR(at(Sigmoid::kLongTail), 1 / (d * d * (1 / v - 1) + 1), 1e-12);
  EXPECT_NEAR(at(Sigmoid::kReciprocal), 1 / (d * (1 / v - 1) + 1), 1e-12);
  EXPECT_NEAR(at(Sigmoid::kLinear), 1 - d * (1 - v), 1e-12);
  EXPECT_NEAR(at(Sigmoid::kQuadratic), 1 - d * d * (1 - v), 1e-12);
  const double ck = std::acos(2 * v - 1) / M_PI;
  EXPECT_NEAR(at(Sigmoid::kCosine), (1 + std::cos(M_PI * d * ck)) / 2, 1e-12);
  const double t = std::tanh(d * std::atanh(std::sqrt(1 - v)));
  EXPECT_NEAR(at(Sigmoid::kTanhSquared), 1 - t * t, 1e-12);
}

TEST(Tolerance, FiniteSupportSigmoidsReachZero) {
  // cartpole's small_control: quadratic with value_at_margin 0 is max(0, 1 - u²).
  for (double u : {0.0, 0.3, 0.9, 1.0, 1.5}) {
    EXPECT_NEAR(Tolerance(u, 0, 0, 1.0, Sigmoid::kQuadratic, 0.0), std::max(0.0, 1 - u * u), 1e-12);
  }
  EXPECT_EQ(Tolerance(10.0, 0, 0, 1.0, Sigmoid::kLinear, 0.0), 0.0);
  EXPECT_EQ(Tolerance(10.0, 0, 0, 1.0, Sigmoid::kCosine, 0.0), 0.0);
}

TEST(LocomotionReward, VariantsAndOverrides) {
  const LocomotionReward::Defaults defaults{.default_ctrl_cost_weight = 0.5, .verysparse_delay = 2.0};
  auto resolve = [&](std::string_view variant, TaskOptions options = {}) {
    return LocomotionReward::Resolve({.id = "ant", .variant = variant, .options = options}, defaults);
  };
  const float a[2] = {1.0f, -2.0f};  // Σa² = 5
  const auto dense = resolve("dense");
  EXPECT_FALSE(dense.position_delay);
  EXPECT_NEAR(dense.Reward(true, 1.0, 1.1, 0.05, 1.1, 9.0, a, 2), 1 + 2.0 - 2.5, 1e-12);
  EXPECT_NEAR(dense.Reward(false, 1.0, 1.1, 0.05, 1.1, 9.0, a, 2), 2.0 - 2.5, 1e-12);
  const auto sparse = resolve("sparse");
  EXPECT_TRUE(sparse.position_delay);
  EXPECT_EQ(sparse.delay, 0.0);
  EXPECT_NEAR(sparse.Reward(true, 0, 0, 0.05, 0.0, 3.0, a, 2), 3.0 - 2.5, 1e-12);
  EXPECT_NEAR(sparse.Reward(true, 0, 0, 0.05, -0.1, 3.0, a, 2), -2.5, 1e-12);
  const auto very = resolve("verysparse");
  EXPECT_EQ(very.delay, 2.0);
  EXPECT_NEAR(very.Reward(true, 0, 0, 0.05, 1.9, 3.0, a, 2), -2.5, 1e-12);
  EXPECT_NEAR(very.Reward(true, 0, 0, 0.05, 2.0, 3.0, a, 2), 0.5, 1e-12);
  const auto custom = resolve("verysparse", {.delay = 3.5, .ctrl_cost_weight = 0.001});
  EXPECT_EQ(custom.delay, 3.5);
  EXPECT_EQ(custom.ctrl_cost_weight, 0.001);
  EXPECT_EQ(custom.Describe(), "position-delay c=3.5 w=0.001");
  EXPECT_TRUE(resolve("dense", {.delay = 1.0}).position_delay);
  EXPECT_THROW(resolve("dense", {.ctrl_cost_weight = std::nan("")}), core::Error);
  EXPECT_THROW(resolve("dense", {.delay = INFINITY}), core::Error);
}

}  // namespace
}  // namespace pbac::vecenv
