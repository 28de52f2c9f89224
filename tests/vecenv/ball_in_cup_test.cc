// dm_control ball_in_cup-catch against ../shared/spec/environments.md §1.2, §10, §14.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/rng.h"
#include "test_util.h"

namespace pbac::vecenv {
namespace {

using testing::DataOf;
using testing::MakeMujocoTask;

constexpr const char* kId = "ball_in_cup-catch";
constexpr double kInBox = 0.05 - 0.025;  // target half-size minus ball radius (§10.5)

// The reward by hand from the state: the target site is the cup body's (0, 0, -0.05) and the cup
// never rotates (slide joints only), so the target is at (cup_x, 0.55 + cup_z); the ball body at
// (ball_x, 0.2 + ball_z).
double RewardByHand(const mjData* d) {
  const double dx = d->qpos[0] - d->qpos[2];
  const double dz = (0.55 + d->qpos[1]) - (0.2 + d->qpos[3]);
  return std::abs(dx) < kInBox && std::abs(dz) < kInBox ? 1.0 : 0.0;
}

TEST(BallInCup, SpecAndModel) {
  auto task = MakeMujocoTask(kId);
  testing::ExpectTaskFacts(*task, {.obs_dim = 8, .act_dim = 2, .action_scale = 1.0,
                                   .frame_skip = 10, .timestep = 0.002, .max_episode_steps = 1000,
                                   .post_step = PostStep::kStep1, .nq = 4, .nv = 4, .nu = 2,
                                   .nbody = 3, .integrator = mjINT_EULER});
  const mjModel& m = task->model();
  EXPECT_EQ(m.ntendon, 1);
  EXPECT_FALSE(m.opt.disableflags & mjDSBL_CONTACT);
  EXPECT_DOUBLE_EQ(m.opt.gravity[2], -9.81);
  for (int j = 0; j < 4; ++j) {
    EXPECT_EQ(m.jnt_type[j], mjJNT_SLIDE);
    EXPECT_EQ(m.jnt_limited[j], 0);
    EXPECT_DOUBLE_EQ(m.dof_damping[j], j < 2 ? 3.0 : 0.0);
    EXPECT_DOUBLE_EQ(m.jnt_stiffness[j], j < 2 ? 20.0 : 0.0);
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_DOUBLE_EQ(m.actuator_gear[6 * i], 5.0);
    EXPECT_EQ(m.actuator_ctrllimited[i], 1);
    EXPECT_DOUBLE_EQ(m.actuator_ctrlrange[2 * i], -1.0);
    EXPECT_DOUBLE_EQ(m.actuator_ctrlrange[2 * i + 1], 1.0);
  }
  // The string: spatial tendon, length limit [0, 0.3].
  EXPECT_EQ(m.tendon_limited[0], 1);
  EXPECT_DOUBLE_EQ(m.tendon_range[0], 0.0);
  EXPECT_DOUBLE_EQ(m.tendon_range[1], 0.3);
  const int target = mj_name2id(&m, mjOBJ_SITE, "target");
  ASSERT_GE(target, 0);
  EXPECT_EQ(m.site_type[target], mjGEOM_BOX);
  EXPECT_DOUBLE_EQ(m.site_size[3 * target], 0.05);
  EXPECT_DOUBLE_EQ(m.site_size[3 * target + 1], 0.006);
  EXPECT_DOUBLE_EQ(m.site_size[3 * target + 2], 0.05);
  const int ball = mj_name2id(&m, mjOBJ_GEOM, "ball");
  ASSERT_GE(ball, 0);
  EXPECT_DOUBLE_EQ(m.geom_size[3 * ball], 0.025);
}

TEST(BallInCup, BodyMasses) {  // §14.1
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  EXPECT_NEAR(m.body_mass[testing::BodyId(m, "cup")], 0.065153, 1e-6);
  EXPECT_NEAR(m.body_mass[testing::BodyId(m, "ball")], 0.065450, 1e-6);
  double total = 0;
  for (int b = 1; b < m.nbody; ++b) total += m.body_mass[b];
  EXPECT_NEAR(total, 0.130603, 1e-6);
}

TEST(BallInCup, RolloutFingerprintMatchesOriginalModel) {  // §14.2: 10 sub-steps, then mj_step1
  auto task = MakeMujocoTask(kId);
  const auto f = testing::RunFingerprint(*task, -1, 0.0, false, /*step1=*/true);
  EXPECT_NEAR(f.qpos[0], 0.136613, 1e-6);
  EXPECT_NEAR(f.qpos[1], -0.044571, 1e-6);
  EXPECT_NEAR(f.qpos[2], 0.002116, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 0.208292, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 2.257726, 1e-6);
}

// Every step's observation and reward recomputed from the state. Half the episodes start with the
// ball resting in the cup and a gentle action (reward 1 steps), the others from a normal reset
// with random actions.
TEST(BallInCup, RewardAndObservationFromState) {
  auto task = MakeMujocoTask(kId);
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  const mjModel& m = task->model();
  const int target = mj_name2id(&m, mjOBJ_SITE, "target");
  const int ball = testing::BodyId(m, "ball");
  core::RngStream reset_rng(31, core::StreamPurpose::kTest, 0);
  core::RngStream action_rng(31, core::StreamPurpose::kTest, 1);
  float obs[8];
  int rewarded = 0, unrewarded = 0;
  double max_length = 0;
  for (int episode = 0; episode < 6; ++episode) {
    env->Reset(reset_rng, obs);
    const bool in_cup = episode % 2 == 0;
    if (in_cup) {  // ball centre at the target centre, at rest
      d->qpos[2] = 0.0;
      d->qpos[3] = 0.35;
      mj_forward(&m, d);
    }
    for (int t = 0; t < 200; ++t) {
      float a[2];
      for (float& ai : a) {
        ai = static_cast<float>(in_cup ? 0.05 * action_rng.Uniform(-1, 1)
                                       : action_rng.Uniform(-1, 1));
      }
      const StepOutcome out = env->Step(a, obs);
      ASSERT_FALSE(out.physics_fault);
      EXPECT_FALSE(out.terminated);
      EXPECT_EQ(d->ctrl[0], static_cast<double>(a[0]));  // ctrl = action (§1.2)
      EXPECT_EQ(d->ctrl[1], static_cast<double>(a[1]));
      // mj_step1 ran: positions match the final qpos.
      EXPECT_NEAR(d->site_xpos[3 * target], d->qpos[0], 1e-12);
      EXPECT_NEAR(d->site_xpos[3 * target + 2], 0.55 + d->qpos[1], 1e-12);
      EXPECT_NEAR(d->xpos[3 * ball], d->qpos[2], 1e-12);
      EXPECT_NEAR(d->xpos[3 * ball + 2], 0.2 + d->qpos[3], 1e-12);
      for (int i = 0; i < 4; ++i) {
        EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i]));
        EXPECT_EQ(obs[4 + i], static_cast<float>(d->qvel[i]));
      }
      EXPECT_EQ(out.reward, RewardByHand(d)) << "episode " << episode << " step " << t;
      rewarded += out.reward == 1.0;
      unrewarded += out.reward == 0.0;
      // The string is a soft length limit: it never stretches far beyond 0.3 m.
      EXPECT_LT(d->ten_length[0], 0.3 + 0.03);
      max_length = std::max(max_length, d->ten_length[0]);
    }
  }
  EXPECT_GT(rewarded, 300) << "the ball placed in the cup should stay there";
  EXPECT_GT(unrewarded, 0);
  EXPECT_GT(max_length, 0.3) << "random actions should pull the string taut";
  std::printf("rewarded %d / %d steps, max string length %.6f\n", rewarded,
              rewarded + unrewarded, max_length);
}

// The in-box test is strict, with half-widths 0.025 in x and z, and ignores y (§10.5).
TEST(BallInCup, RewardBoxBoundaries) {
  auto task = MakeMujocoTask(kId);
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  const mjModel& m = task->model();
  core::RngStream rng(3, core::StreamPurpose::kTest, 0);
  float obs[8];
  env->Reset(rng, obs);
  const float a[2] = {0, 0};
  const double cup_x = 0.07, cup_z = -0.03;
  auto reward_at = [&](double dx, double dz) {  // dx, dz = target − ball
    d->qpos[0] = cup_x;
    d->qpos[1] = cup_z;
    d->qpos[2] = cup_x - dx;
    d->qpos[3] = 0.35 + cup_z - dz;
    mj_forward(&m, d);
    return task->AfterStep(d, PreStep{}, a, obs).reward;
  };
  EXPECT_EQ(reward_at(0, 0), 1.0);
  for (double s : {1.0, -1.0}) {
    EXPECT_EQ(reward_at(s * (kInBox - 1e-6), 0), 1.0);
    EXPECT_EQ(reward_at(s * (kInBox + 1e-6), 0), 0.0);
    EXPECT_EQ(reward_at(0, s * (kInBox - 1e-6)), 1.0);
    EXPECT_EQ(reward_at(0, s * (kInBox + 1e-6)), 0.0);
    EXPECT_EQ(reward_at(s * (kInBox - 1e-6), -s * (kInBox - 1e-6)), 1.0);
    EXPECT_EQ(reward_at(s * (kInBox + 1e-6), s * (kInBox - 1e-6)), 0.0);
  }
  EXPECT_EQ(reward_at(0.2, 0.2), 0.0);
}

TEST(BallInCup, ResetDistributionIsContactFree) {  // §10.3
  auto task = MakeMujocoTask(kId);
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  core::RngStream rng(7, core::StreamPurpose::kTest, 0);
  constexpr int kResets = 20000;
  double s_x = 0, s_z = 0, min_x = 1, max_x = -1, min_z = 1, max_z = -1;
  int in_cup = 0;
  float obs[8];
  for (int r = 0; r < kResets; ++r) {
    env->Reset(rng, obs);
    ASSERT_EQ(d->ncon, 0) << "reset " << r;
    ASSERT_EQ(d->qpos[0], 0.0);
    ASSERT_EQ(d->qpos[1], 0.0);
    for (int i = 0; i < 4; ++i) {
      ASSERT_EQ(d->qvel[i], 0.0);
      ASSERT_EQ(obs[i], static_cast<float>(d->qpos[i]));
      ASSERT_EQ(obs[4 + i], 0.0f);
    }
    ASSERT_EQ(d->ctrl[0], 0.0);
    ASSERT_EQ(d->ctrl[1], 0.0);
    const double x = d->qpos[2], z = d->qpos[3];
    ASSERT_GE(x, -0.2);
    ASSERT_LT(x, 0.2);
    ASSERT_GE(z, 0.2);
    ASSERT_LT(z, 0.5);
    s_x += x, s_z += z;
    min_x = std::min(min_x, x), max_x = std::max(max_x, x);
    min_z = std::min(min_z, z), max_z = std::max(max_z, z);
    in_cup += RewardByHand(d) == 1.0;
  }
  const double n = kResets;
  // Rejection removes a region symmetric in x, so the x mean stays 0; the extremes are reached.
  EXPECT_NEAR(s_x / n, 0.0, 0.003);
  EXPECT_GT(s_z / n, 0.3);
  EXPECT_LT(s_z / n, 0.4);
  EXPECT_LT(min_x, -0.199);
  EXPECT_GT(max_x, 0.199);
  EXPECT_LT(min_z, 0.201);
  EXPECT_GT(max_z, 0.499);
  // The ball can start inside the cup (contact-free), which already earns reward 1.
  EXPECT_GT(in_cup, 0);
}

TEST(BallInCup, HasNoTaskOptions) {
  EXPECT_THROW(MakeTask(kId, {.delay = 1.0}), core::Error);
  EXPECT_THROW(MakeTask(kId, {.ctrl_cost_weight = 0.1}), core::Error);
}

}  // namespace
}  // namespace pbac::vecenv
