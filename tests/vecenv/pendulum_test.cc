// Gymnasium Pendulum-v1 (analytic, no MuJoCo): spec, one step against a hand-computed step,
// reward with angle normalisation, observation, truncation at 200 through VecEnv, reset ranges.
#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"
#include "vecenv/vec_env.h"

namespace pbac::vecenv {
namespace {

constexpr double kPi = std::numbers::pi;

// Gymnasium's angle_normalize: ((x + π) % 2π) − π with Python's (floored) modulo.
double AngleNormalize(double x) { return x - 2 * kPi * std::floor((x + kPi) / (2 * kPi)); }

// One Pendulum-v1 step written out by hand (g = 10, m = l = 1, dt = 0.05).
struct Hand {
  double th, thdot, reward;
};
Hand HandStep(double th, double thdot, double u) {
  const double reward = -(AngleNormalize(th) * AngleNormalize(th) + 0.1 * thdot * thdot +
                          0.001 * u * u);
  double new_thdot = thdot + (3 * 10.0 / (2 * 1.0) * std::sin(th) + 3.0 / (1.0 * 1.0) * u) * 0.05;
  new_thdot = std::min(8.0, std::max(-8.0, new_thdot));
  return {th + new_thdot * 0.05, new_thdot, reward};
}

TEST(Pendulum, Spec) {
  auto task = MakeTask("pendulum");
  const TaskSpec& s = task->spec();
  EXPECT_EQ(s.id, "pendulum");
  EXPECT_EQ(s.obs_dim, 3);
  EXPECT_EQ(s.act_dim, 1);
  EXPECT_DOUBLE_EQ(s.action_scale, 2.0);
  EXPECT_EQ(s.frame_skip, 1);
  EXPECT_DOUBLE_EQ(s.timestep, 0.05);
  EXPECT_DOUBLE_EQ(s.dt(), 0.05);
  EXPECT_EQ(s.max_episode_steps, 200);
  EXPECT_THROW(MakeTask("pendulum", {.delay = 1.0}), core::Error);
}

TEST(Pendulum, HandComputedStep) {
  // The env's state is private: recover it from the reset observation (θ = atan2(sin θ, cos θ),
  // float precision) and compare one step against the hand step from there.
  auto task = MakeTask("pendulum");
  auto env = task->MakeInstance();
  core::RngStream rng(3, core::StreamPurpose::kTest, 0);
  float obs[3];
  env->Reset(rng, obs);
  double th = std::atan2(obs[1], obs[0]), thdot = obs[2];
  const float a = 0.75f;  // u = 1.5
  const StepOutcome out = env->Step(&a, obs);
  const Hand h = HandStep(th, thdot, 1.5);
  EXPECT_FALSE(out.terminated);
  EXPECT_FALSE(out.physics_fault);
  EXPECT_NEAR(out.reward, h.reward, 1e-5);
  EXPECT_NEAR(obs[0], std::cos(h.th), 1e-5);
  EXPECT_NEAR(obs[1], std::sin(h.th), 1e-5);
  EXPECT_NEAR(obs[2], h.thdot, 1e-5);
  // The literal numbers of one step from θ = π/2, θ̇ = 0, u = 2: θ̇' = 0.05·(15 + 6) = 1.05,
  // θ' = π/2 + 0.0525, reward = −(π²/4 + 0.004).
  const Hand lit = HandStep(kPi / 2, 0.0, 2.0);
  EXPECT_NEAR(lit.thdot, 1.05, 1e-12);
  EXPECT_NEAR(lit.th, kPi / 2 + 0.0525, 1e-12);
  EXPECT_NEAR(lit.reward, -(kPi * kPi / 4 + 0.004), 1e-12);
}

TEST(Pendulum, RolloutMatchesHandStepsIncludingWoundUpAngles) {
  auto task = MakeTask("pendulum");
  auto env = task->MakeInstance();
  core::RngStream rng(7, core::StreamPurpose::kTest, 0);
  core::RngStream action_rng(7, core::StreamPurpose::kTest, 1);
  float obs[3];
  env->Reset(rng, obs);
  // Pump energy (full torque along θ̇) for 300 steps: the pendulum swings up and spins, θ winds
  // up past ±π many times and θ̇ saturates at 8, so both the angle normalisation in the reward and
  // the speed clip are exercised. Then random actions.
  double unwrapped = std::atan2(obs[1], obs[0]);
  int saturated = 0;
  for (int t = 0; t < 400; ++t) {
    const double th = std::atan2(obs[1], obs[0]);  // in (−π, π]: the reward's normalised angle
    const double thdot = obs[2];
    const float a =
        static_cast<float>(t < 300 ? (thdot >= 0 ? 1.0 : -1.0) : action_rng.Uniform(-1, 1));
    const StepOutcome out = env->Step(&a, obs);
    const Hand h = HandStep(th, thdot, 2.0 * a);
    ASSERT_NEAR(out.reward, h.reward, 1e-4) << "step " << t;
    ASSERT_LE(out.reward, 0.0);
    ASSERT_GE(out.reward, -(kPi * kPi + 0.1 * 64 + 0.001 * 4) - 1e-9);
    ASSERT_NEAR(obs[0], std::cos(h.th), 1e-4) << "step " << t;
    ASSERT_NEAR(obs[1], std::sin(h.th), 1e-4) << "step " << t;
    ASSERT_NEAR(obs[2], h.thdot, 1e-4) << "step " << t;
    ASSERT_LE(std::abs(obs[2]), 8.0f);
    ASSERT_NEAR(obs[0] * obs[0] + obs[1] * obs[1], 1.0, 1e-6);
    EXPECT_FALSE(out.terminated);
    saturated += std::abs(obs[2]) == 8.0f;
    unwrapped += obs[2] * 0.05;
  }
  EXPECT_GT(saturated, 10) << "the speed clip should have been reached";
  EXPECT_GT(std::abs(unwrapped), 6 * kPi) << "the angle should have wound up several turns";
}

TEST(Pendulum, RewardUsesTheNormalisedPreStepAngle) {
  // Hanging down at θ ≈ π the cost is ≈ π², whichever side of π the state is, and it reads the
  // state before the update (the step's own motion does not enter the reward).
  auto task = MakeTask("pendulum");
  auto env = task->MakeInstance();
  core::RngStream rng(11, core::StreamPurpose::kTest, 0);
  float obs[3];
  for (int r = 0; r < 200; ++r) {
    env->Reset(rng, obs);
    const double th = std::atan2(obs[1], obs[0]), thdot = obs[2];
    const float a = -1.0f;
    const StepOutcome out = env->Step(&a, obs);
    EXPECT_NEAR(out.reward, -(th * th + 0.1 * thdot * thdot + 0.001 * 4.0), 1e-5);
  }
  EXPECT_NEAR(AngleNormalize(kPi), -kPi, 1e-12);  // [−π, π): +π maps to −π
  EXPECT_NEAR(AngleNormalize(3 * kPi + 0.25), -kPi + 0.25, 1e-12);
  EXPECT_NEAR(AngleNormalize(-5 * kPi + 0.5), -kPi + 0.5, 1e-12);
}

TEST(Pendulum, ResetIsUniformOverAngleAndVelocityRanges) {
  auto task = MakeTask("pendulum");
  auto env = task->MakeInstance();
  core::RngStream rng(5, core::StreamPurpose::kTest, 0);
  constexpr int kResets = 20000;
  double sum_th = 0, sum_th_sq = 0, sum_w = 0, sum_w_sq = 0;
  double min_th = 10, max_th = -10, min_w = 10, max_w = -10;
  float obs[3];
  for (int r = 0; r < kResets; ++r) {
    env->Reset(rng, obs);
    const double th = std::atan2(obs[1], obs[0]), w = obs[2];
    ASSERT_LE(std::abs(w), 1.0);
    sum_th += th, sum_th_sq += th * th, sum_w += w, sum_w_sq += w * w;
    min_th = std::min(min_th, th), max_th = std::max(max_th, th);
    min_w = std::min(min_w, w), max_w = std::max(max_w, w);
  }
  // U(−π, π): mean 0, variance π²/3; U(−1, 1): mean 0, variance 1/3.
  EXPECT_NEAR(sum_th / kResets, 0.0, 5 * kPi / std::sqrt(3.0 * kResets));
  EXPECT_NEAR(sum_th_sq / kResets, kPi * kPi / 3, 0.1);
  EXPECT_NEAR(sum_w / kResets, 0.0, 5 / std::sqrt(3.0 * kResets));
  EXPECT_NEAR(sum_w_sq / kResets, 1.0 / 3, 0.01);
  EXPECT_LT(min_th, -kPi + 0.01);
  EXPECT_GT(max_th, kPi - 0.01);
  EXPECT_LT(min_w, -0.99);
  EXPECT_GT(max_w, 0.99);
}

TEST(Pendulum, VecEnvTruncatesAt200AndNeverTerminates) {
  auto task = MakeTask("pendulum");
  constexpr int kEnvs = 3;
  VecEnv envs(task, {.num_envs = kEnvs, .seed = 9});
  core::ThreadPool pool(2);
  StepBuffers buf(envs);
  std::vector<float> actions(kEnvs, 0.3f);
  envs.Reset(pool, buf.obs_view());
  for (int t = 1; t <= 600; ++t) {
    envs.Step(pool, {actions.data(), kEnvs, 1}, buf.view());
    for (int i = 0; i < kEnvs; ++i) {
      ASSERT_EQ(buf.terminated[i], 0) << t;
      ASSERT_EQ(buf.truncated[i], t % 200 == 0 ? 1 : 0) << t;
      ASSERT_EQ(buf.physics_reset[i], 0) << t;
    }
  }
  EXPECT_EQ(envs.TotalCounters().episodes, 3 * kEnvs);
}

}  // namespace
}  // namespace pbac::vecenv
