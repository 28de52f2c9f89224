// dm_control reacher easy / hard against ../shared/spec/environments.md §1.2, §8, §11, §14.
// Each env's target lives in its mjData: userdata[0..1] = (x, y), userdata[2] = radius.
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

constexpr double kPi = std::numbers::pi;
constexpr double kWristLimit = 160.0 * kPi / 180.0;

// Finger position by hand: arm and hand links of 0.12 m each, rotating about z (§11.1).
void FingerXY(double shoulder, double wrist, double& x, double& y) {
  x = 0.12 * std::cos(shoulder) + 0.12 * std::cos(shoulder + wrist);
  y = 0.12 * std::sin(shoulder) + 0.12 * std::sin(shoulder + wrist);
}

TEST(Reacher, SpecAndModel) {
  for (const char* id : {"reacher-easy", "reacher-hard"}) {
    auto task = MakeMujocoTask(id);
    testing::ExpectTaskFacts(*task, {.obs_dim = 6, .act_dim = 2, .action_scale = 1.0,
                                     .frame_skip = 1, .timestep = 0.02, .max_episode_steps = 1000,
                                     .post_step = PostStep::kStep1, .nq = 2, .nv = 2, .nu = 2,
                                     .nbody = 4, .integrator = mjINT_EULER});
    const mjModel& m = task->model();
    EXPECT_GE(m.nuserdata, 3);
    EXPECT_TRUE(m.opt.disableflags & mjDSBL_CONTACT);
    EXPECT_EQ(m.jnt_limited[0], 0);
    EXPECT_EQ(m.jnt_limited[1], 1);
    EXPECT_NEAR(m.jnt_range[2], -kWristLimit, 1e-12);
    EXPECT_NEAR(m.jnt_range[3], kWristLimit, 1e-12);
    for (int i = 0; i < 2; ++i) {
      EXPECT_DOUBLE_EQ(m.dof_damping[i], 0.01);
      EXPECT_DOUBLE_EQ(m.dof_armature[i], 0.0);
      EXPECT_DOUBLE_EQ(m.actuator_gear[6 * i], 0.05);
      EXPECT_EQ(m.actuator_ctrllimited[i], 1);
      EXPECT_DOUBLE_EQ(m.actuator_ctrlrange[2 * i], -1.0);
      EXPECT_DOUBLE_EQ(m.actuator_ctrlrange[2 * i + 1], 1.0);
    }
    const int finger = mj_name2id(&m, mjOBJ_GEOM, "finger");
    ASSERT_GE(finger, 0);
    EXPECT_DOUBLE_EQ(m.geom_size[3 * finger], 0.01);
  }
}

TEST(Reacher, BodyMasses) {  // §14.1
  auto task = MakeMujocoTask("reacher-easy");
  const mjModel& m = task->model();
  EXPECT_NEAR(m.body_mass[testing::BodyId(m, "arm")], 0.041888, 1e-6);
  EXPECT_NEAR(m.body_mass[testing::BodyId(m, "hand")], 0.035605, 1e-6);
  EXPECT_NEAR(m.body_mass[testing::BodyId(m, "finger")], 0.004189, 1e-6);
  double total = 0;
  for (int b = 1; b < m.nbody; ++b) total += m.body_mass[b];
  EXPECT_NEAR(total, 0.081681, 1e-6);
}

TEST(Reacher, RolloutFingerprintMatchesOriginalModel) {  // §14.2: 1 sub-step, then mj_step1
  auto task = MakeMujocoTask("reacher-hard");
  const auto f = testing::RunFingerprint(*task, -1, 0.0, false, /*step1=*/true);
  EXPECT_NEAR(f.qpos[0], 0.317968, 1e-6);
  EXPECT_NEAR(f.qpos[1], -0.020415, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 0.338382, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 7.759988, 1e-6);
}

// Rollout with a pursuit controller (so the reward region is visited) plus noise; every step's
// observation and reward are recomputed from the state.
void CheckRollout(const char* id, double target_radius) {
  auto task = MakeMujocoTask(id);
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  const mjModel& m = task->model();
  const int finger = mj_name2id(&m, mjOBJ_GEOM, "finger");
  core::RngStream reset_rng(21, core::StreamPurpose::kTest, 0);
  core::RngStream action_rng(21, core::StreamPurpose::kTest, 1);
  float obs[6];
  int rewarded = 0;
  double min_dist = 1;
  for (int episode = 0; episode < 4; ++episode) {
    env->Reset(reset_rng, obs);
    EXPECT_DOUBLE_EQ(d->userdata[2], target_radius);
    const double tx = d->userdata[0], ty = d->userdata[1];
    for (int t = 0; t < 300; ++t) {
      // Jacobian-transpose pursuit of the target with damping, in actuator units.
      const double q0 = d->qpos[0], q1 = d->qpos[1];
      const double ex = obs[2], ey = obs[3];
      const double j00 = -0.12 * std::sin(q0) - 0.12 * std::sin(q0 + q1);
      const double j01 = -0.12 * std::sin(q0 + q1);
      const double j10 = 0.12 * std::cos(q0) + 0.12 * std::cos(q0 + q1);
      const double j11 = 0.12 * std::cos(q0 + q1);
      float a[2];
      a[0] = static_cast<float>(std::clamp(100 * (j00 * ex + j10 * ey) - 1.0 * d->qvel[0] +
                                               0.1 * action_rng.Uniform(-1, 1), -1.0, 1.0));
      a[1] = static_cast<float>(std::clamp(100 * (j01 * ex + j11 * ey) - 1.0 * d->qvel[1] +
                                               0.1 * action_rng.Uniform(-1, 1), -1.0, 1.0));
      const StepOutcome out = env->Step(a, obs);
      ASSERT_FALSE(out.physics_fault);
      EXPECT_FALSE(out.terminated);
      EXPECT_EQ(d->ctrl[0], static_cast<double>(a[0]));  // ctrl = action (§1.2)
      EXPECT_EQ(d->ctrl[1], static_cast<double>(a[1]));
      // The target never moves within an episode.
      EXPECT_EQ(d->userdata[0], tx);
      EXPECT_EQ(d->userdata[1], ty);
      // mj_step1 ran: the finger geom matches the final joint angles.
      double fx, fy;
      FingerXY(d->qpos[0], d->qpos[1], fx, fy);
      EXPECT_NEAR(d->geom_xpos[3 * finger], fx, 1e-12);
      EXPECT_NEAR(d->geom_xpos[3 * finger + 1], fy, 1e-12);
      EXPECT_EQ(obs[0], static_cast<float>(d->qpos[0]));
      EXPECT_EQ(obs[1], static_cast<float>(d->qpos[1]));
      EXPECT_NEAR(obs[2], tx - fx, 1e-6);
      EXPECT_NEAR(obs[3], ty - fy, 1e-6);
      EXPECT_EQ(obs[4], static_cast<float>(d->qvel[0]));
      EXPECT_EQ(obs[5], static_cast<float>(d->qvel[1]));
      const double dist = std::hypot(tx - fx, ty - fy);
      if (std::abs(dist - (target_radius + 0.01)) > 1e-9) {
        EXPECT_EQ(out.reward, dist <= target_radius + 0.01 ? 1.0 : 0.0) << "step " << t;
      }
      EXPECT_TRUE(out.reward == 0.0 || out.reward == 1.0);
      rewarded += out.reward == 1.0;
      min_dist = std::min(min_dist, dist);
    }
  }
  EXPECT_GT(rewarded, 0) << "the pursuit controller should reach the target; closest " << min_dist;
}

TEST(Reacher, EasyRewardAndObservationFromState) { CheckRollout("reacher-easy", 0.05); }
TEST(Reacher, HardRewardAndObservationFromState) { CheckRollout("reacher-hard", 0.015); }

// Reward bound = target radius + finger radius (0.06 easy, 0.025 hard), inclusive (§11.5).
TEST(Reacher, TargetRadii) {
  for (auto [id, bound] : {std::pair{"reacher-easy", 0.06}, std::pair{"reacher-hard", 0.025}}) {
    auto task = MakeMujocoTask(id);
    auto env = task->MakeInstance();
    mjData* d = DataOf(*env);
    const mjModel& m = task->model();
    core::RngStream rng(2, core::StreamPurpose::kTest, 0);
    float obs[6];
    env->Reset(rng, obs);
    const float a[2] = {0, 0};
    auto reward_at = [&](double distance) {
      d->qpos[0] = 0.3;
      d->qpos[1] = -0.7;
      mj_forward(&m, d);
      double fx, fy;
      FingerXY(0.3, -0.7, fx, fy);
      const double dir = 0.4;
      d->userdata[0] = fx + distance * std::cos(dir);
      d->userdata[1] = fy + distance * std::sin(dir);
      const double r = task->AfterStep(d, PreStep{}, a, obs).reward;
      EXPECT_NEAR(std::hypot(obs[2], obs[3]), distance, 1e-6);
      return r;
    };
    EXPECT_EQ(reward_at(0.0), 1.0) << id;
    EXPECT_EQ(reward_at(bound * 0.999), 1.0) << id;
    EXPECT_EQ(reward_at(bound * 1.001), 0.0) << id;
    EXPECT_EQ(reward_at(0.2), 0.0) << id;
  }
}

TEST(Reacher, ResetDistributions) {  // §11.3
  auto task = MakeMujocoTask("reacher-hard");
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  core::RngStream rng(5, core::StreamPurpose::kTest, 0);
  constexpr int kResets = 20000;
  double s_sh = 0, s_sh2 = 0, s_wr = 0, s_wr2 = 0, s_rho = 0, s_rho2 = 0, s_x = 0, s_y = 0;
  double min_rho = 1, max_rho = 0, max_wr = 0;
  float obs[6];
  for (int r = 0; r < kResets; ++r) {
    env->Reset(rng, obs);
    const double sh = d->qpos[0], wr = d->qpos[1];
    ASSERT_GE(sh, -kPi);
    ASSERT_LT(sh, kPi);
    ASSERT_LE(std::abs(wr), kWristLimit);
    ASSERT_EQ(d->qvel[0], 0.0);
    ASSERT_EQ(d->qvel[1], 0.0);
    ASSERT_EQ(d->ctrl[0], 0.0);
    ASSERT_EQ(d->ctrl[1], 0.0);
    const double x = d->userdata[0], y = d->userdata[1], rho = std::hypot(x, y);
    ASSERT_GE(rho, 0.05 - 1e-12);
    ASSERT_LE(rho, 0.20 + 1e-12);
    double fx, fy;
    FingerXY(sh, wr, fx, fy);
    ASSERT_NEAR(obs[2], x - fx, 1e-6);
    ASSERT_NEAR(obs[3], y - fy, 1e-6);
    ASSERT_EQ(obs[4], 0.0f);
    ASSERT_EQ(obs[5], 0.0f);
    s_sh += sh, s_sh2 += sh * sh, s_wr += wr, s_wr2 += wr * wr;
    s_rho += rho, s_rho2 += rho * rho, s_x += x, s_y += y;
    min_rho = std::min(min_rho, rho), max_rho = std::max(max_rho, rho);
    max_wr = std::max(max_wr, std::abs(wr));
  }
  const double n = kResets;
  EXPECT_NEAR(s_sh / n, 0.0, 5 * kPi / std::sqrt(3 * n));
  EXPECT_NEAR(s_sh2 / n, kPi * kPi / 3, 0.1);
  EXPECT_NEAR(s_wr / n, 0.0, 5 * kWristLimit / std::sqrt(3 * n));
  EXPECT_NEAR(s_wr2 / n, kWristLimit * kWristLimit / 3, 0.08);
  EXPECT_GT(max_wr, kWristLimit - 0.01);
  // ρ ~ U(0.05, 0.2): mean 0.125, variance 0.15²/12; the angle is uniform, so x, y average 0.
  const double mean_rho = s_rho / n;
  EXPECT_NEAR(mean_rho, 0.125, 0.002);
  EXPECT_NEAR(s_rho2 / n - mean_rho * mean_rho, 0.15 * 0.15 / 12, 1e-4);
  EXPECT_LT(min_rho, 0.051);
  EXPECT_GT(max_rho, 0.199);
  EXPECT_NEAR(s_x / n, 0.0, 0.003);
  EXPECT_NEAR(s_y / n, 0.0, 0.003);
}

TEST(Reacher, HasNoTaskOptions) {
  EXPECT_THROW(MakeTask("reacher-easy", {.delay = 1.0}), core::Error);
  EXPECT_THROW(MakeTask("reacher-hard", {.ctrl_cost_weight = 0.1}), core::Error);
}

}  // namespace
}  // namespace pbac::vecenv
