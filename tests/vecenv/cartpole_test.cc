// dm_control cartpole swingup / swingup_sparse against ../shared/spec/environments.md §8, §9, §14.
#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/rng.h"
#include "test_util.h"

namespace pbac::vecenv {
namespace {

using testing::DataOf;
using testing::MakeMujocoTask;

TEST(Cartpole, SpecAndModel) {
  auto task = MakeMujocoTask("cartpole-swingup");
  testing::ExpectTaskFacts(*task, {.obs_dim = 5, .act_dim = 1, .action_scale = 1.0, .frame_skip = 1,
                                   .timestep = 0.01, .max_episode_steps = 1000,
                                   .post_step = PostStep::kStep1, .nq = 2, .nv = 2, .nu = 1,
                                   .nbody = 3, .integrator = mjINT_RK4});
  const mjModel& m = task->model();
  EXPECT_TRUE(m.opt.disableflags & mjDSBL_CONTACT);
  EXPECT_EQ(m.jnt_limited[0], 1);
  EXPECT_DOUBLE_EQ(m.jnt_range[0], -1.8);
  EXPECT_DOUBLE_EQ(m.jnt_range[1], 1.8);
  EXPECT_EQ(m.actuator_gear[0], 10);
}

TEST(Cartpole, BodyMassesAndInertia) {  // §14.1
  auto task = MakeMujocoTask("cartpole-swingup");
  const mjModel& m = task->model();
  const int cart = testing::BodyId(m, "cart"), pole = testing::BodyId(m, "pole_1");
  EXPECT_NEAR(m.body_mass[cart], 1.0, 1e-9);
  EXPECT_NEAR(m.body_mass[pole], 0.1, 1e-9);
  EXPECT_NEAR(m.body_inertia[3 * pole + 0], 0.00942459, 1e-8);
  EXPECT_NEAR(m.body_inertia[3 * pole + 1], 0.00942459, 1e-8);
  EXPECT_NEAR(m.body_inertia[3 * pole + 2], 0.000100104, 1e-9);
}

TEST(Cartpole, RolloutFingerprintMatchesOriginalModel) {  // §14.2: hinge_1 = π, then mj_step1
  auto task = MakeMujocoTask("cartpole-swingup");
  const auto f = testing::RunFingerprint(*task, 1, std::numbers::pi, false, /*step1=*/true);
  EXPECT_NEAR(f.qpos[0], 0.027478, 1e-6);
  EXPECT_NEAR(f.qpos[1], 3.181184, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 3.208662, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 1.537173, 1e-6);
}

double Gaussian01(double x, double margin) { return std::pow(0.1, (x / margin) * (x / margin)); }

// dm_control's swingup rewards written out in closed form (§9.5), from the logged state.
double ExpectedReward(const mjData* d, bool sparse) {
  const double x = d->qpos[0];
  const double c = std::cos(d->qpos[1]);  // hinge angle 0 = up
  if (sparse) return (std::abs(x) <= 0.25 && c >= 0.995) ? 1.0 : 0.0;
  const double u = d->ctrl[0], w = d->qvel[1];
  return (c + 1) / 2 * (4 + std::max(0.0, 1 - u * u)) / 5 * (1 + Gaussian01(w, 5)) / 2 *
         (1 + Gaussian01(x, 2)) / 2;
}

void CheckRollout(const char* id, bool sparse) {
  auto task = MakeMujocoTask(id);
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  core::RngStream reset_rng(11, core::StreamPurpose::kTest, 0);
  core::RngStream action_rng(11, core::StreamPurpose::kTest, 1);
  float obs[5];
  env->Reset(reset_rng, obs);
  int upright_steps = 0, rewarded = 0;
  for (int t = 0; t < 1000; ++t) {
    // A bang-bang swing-up heuristic, so the sparse reward region is actually visited.
    const double energy_push = d->qvel[1] * std::cos(d->qpos[1]) > 0 ? -1.0 : 1.0;
    float a = static_cast<float>(std::clamp(energy_push + 0.2 * action_rng.Uniform(-1, 1), -1.0, 1.0));
    const StepOutcome out = env->Step(&a, obs);
    ASSERT_FALSE(out.physics_fault);
    EXPECT_FALSE(out.terminated);
    EXPECT_NEAR(out.reward, ExpectedReward(d, sparse), 1e-9) << "step " << t;
    upright_steps += std::cos(d->qpos[1]) > 0.9;
    rewarded += out.reward > 0.5;
    // Observation [x, cos θ, sin θ, ẋ, θ̇] of the final state (mj_step1 ran after the step).
    EXPECT_NEAR(obs[0], d->qpos[0], 1e-6);
    EXPECT_NEAR(obs[1], std::cos(d->qpos[1]), 1e-6);
    EXPECT_NEAR(obs[2], std::sin(d->qpos[1]), 1e-6);
    EXPECT_EQ(obs[3], static_cast<float>(d->qvel[0]));
    EXPECT_EQ(obs[4], static_cast<float>(d->qvel[1]));
  }
  EXPECT_GT(upright_steps, 0) << "the rollout should visit the upright region";
  if (sparse) {
    EXPECT_GT(rewarded, 0) << "the rollout should earn the sparse reward";
  }
}

TEST(Cartpole, SwingupRewardAndObservationFromState) { CheckRollout("cartpole-swingup", false); }
TEST(Cartpole, SwingupSparseRewardFromState) { CheckRollout("cartpole-swingup_sparse", true); }

TEST(Cartpole, SparseRewardBoundsAreInclusive) {
  auto task = MakeMujocoTask("cartpole-swingup_sparse");
  DataPtr d = MakeData(task->model());
  const mjModel& m = task->model();
  float obs[5];
  const float a = 0;
  auto reward_at = [&](double x, double angle) {
    mj_resetData(&m, d.get());
    d->qpos[0] = x;
    d->qpos[1] = angle;
    mj_forward(&m, d.get());
    return task->AfterStep(d.get(), PreStep{}, &a, obs).reward;
  };
  EXPECT_EQ(reward_at(0.0, 0.0), 1.0);
  EXPECT_EQ(reward_at(0.25, 0.0), 1.0);
  EXPECT_EQ(reward_at(-0.25, 0.0), 1.0);
  EXPECT_EQ(reward_at(0.2501, 0.0), 0.0);
  EXPECT_EQ(reward_at(0.0, std::acos(0.995) * 0.999), 1.0);
  EXPECT_EQ(reward_at(0.0, std::acos(0.995) * 1.001), 0.0);
  EXPECT_EQ(reward_at(0.0, std::numbers::pi), 0.0);
}

TEST(Cartpole, ResetNoiseIsGaussianAroundHangingDown) {  // §9.3: 0.01·N(0, 1), hinge at π
  auto task = MakeMujocoTask("cartpole-swingup");
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  core::RngStream rng(5, core::StreamPurpose::kTest, 0);
  constexpr int kResets = 4000;
  double sum[4] = {}, sum_sq[4] = {};
  float obs[5];
  for (int r = 0; r < kResets; ++r) {
    env->Reset(rng, obs);
    const double noise[4] = {d->qpos[0], d->qpos[1] - std::numbers::pi, d->qvel[0], d->qvel[1]};
    for (int i = 0; i < 4; ++i) {
      sum[i] += noise[i];
      sum_sq[i] += noise[i] * noise[i];
    }
    EXPECT_EQ(d->ctrl[0], 0.0);
    EXPECT_NEAR(obs[1], -1.0, 1e-2);  // pole hangs down: cos θ ≈ -1
  }
  for (int i = 0; i < 4; ++i) {
    const double mean = sum[i] / kResets;
    EXPECT_NEAR(mean, 0.0, 5 * 0.01 / std::sqrt(kResets)) << i;
    EXPECT_NEAR(std::sqrt(sum_sq[i] / kResets - mean * mean), 0.01, 0.001) << i;
  }
}

TEST(Cartpole, HasNoTaskOptions) {
  EXPECT_THROW(MakeTask("cartpole-swingup", {.delay = 1.0}), core::Error);
  EXPECT_THROW(MakeTask("cartpole-swingup_sparse", {.ctrl_cost_weight = 0.1}), core::Error);
}

}  // namespace
}  // namespace pbac::vecenv
