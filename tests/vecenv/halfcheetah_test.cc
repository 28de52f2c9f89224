// HalfCheetah-v5 and its sparse variant against ../shared/spec/environments.md §4, §7, §14.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "core/rng.h"
#include "test_util.h"

namespace pbac::vecenv {
namespace {

using testing::DataOf;
using testing::MakeMujocoTask;

TEST(HalfCheetah, SpecAndModelDims) {
  auto task = MakeMujocoTask("halfcheetah");
  const TaskSpec& s = task->spec();
  testing::ExpectTaskFacts(*task, {.obs_dim = 17, .act_dim = 6, .action_scale = 1.0,
                                   .frame_skip = 5, .timestep = 0.01, .max_episode_steps = 1000,
                                   .post_step = PostStep::kNone, .nq = 9, .nv = 9, .nu = 6,
                                   .nbody = 8, .integrator = mjINT_EULER});
  EXPECT_EQ(s.reward_variant, "dense healthy=0 forward=1 w=0.1");
  const mjModel& m = task->model();
  EXPECT_DOUBLE_EQ(m.opt.gravity[2], -9.81);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(m.qpos0[i], 0.0) << i;
  const double gears[6] = {120, 90, 60, 120, 60, 30};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(m.actuator_gear[6 * i], gears[i]) << i;
    EXPECT_EQ(m.actuator_ctrlrange[2 * i], -1);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i + 1], 1);
  }
  EXPECT_EQ(MakeMujocoTask("halfcheetah-sparse")->spec().reward_variant,
            "position-delay c=0 w=0.1");
}

TEST(HalfCheetah, BodyMassesAndInertia) {  // §14.1 (settotalmass = 14)
  auto task = MakeMujocoTask("halfcheetah");
  const mjModel& m = task->model();
  const char* names[] = {"torso", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"};
  const double masses[] = {6.250209, 1.543515, 1.587448, 1.095397, 1.438075, 1.200837, 0.884519};
  double total = 0;
  for (int i = 0; i < 7; ++i) {
    const int id = testing::BodyId(m, names[i]);
    EXPECT_EQ(id, i + 1) << names[i];  // body order fixes contact ordering
    EXPECT_NEAR(m.body_mass[id], masses[i], 1e-6) << names[i];
    total += m.body_mass[id];
  }
  EXPECT_NEAR(total, 14.0, 1e-6);
  const int torso = testing::BodyId(m, "torso");
  EXPECT_NEAR(m.body_inertia[3 * torso + 0], 0.897118, 1e-6);
  EXPECT_NEAR(m.body_inertia[3 * torso + 1], 0.885655, 1e-6);
  EXPECT_NEAR(m.body_inertia[3 * torso + 2], 0.0179609, 1e-7);
}

TEST(HalfCheetah, RolloutFingerprintMatchesOriginalModel) {  // §14.2, Σ cfrc_ext² needs rnePost
  auto task = MakeMujocoTask("halfcheetah");
  const auto f = testing::RunFingerprint(*task, -1, 0.0, /*rne_post=*/true);
  EXPECT_NEAR(f.qpos[0], 0.132586, 1e-6);
  EXPECT_NEAR(f.qpos[1], -0.139686, 1e-6);
  EXPECT_NEAR(f.qpos[2], 0.230519, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 2.546468, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 13.630934, 1e-6);
  EXPECT_NEAR(f.sum_cfrc_ext_sq, 0.6321, 1e-4);  // the spec gives 4 decimals
}

// The Gymnasium-v5 reward and observation, recomputed from the state reached; HalfCheetah never
// terminates and pays no healthy bonus.
void CheckRolloutAgainstState(const char* id, bool delay, double c, double w, int steps) {
  int fast = 0;
  const int terminations = testing::CheckStepsAgainstState(
      *MakeMujocoTask(id), steps, testing::QposX,
      [&](const mjData* d, double x_before, const float* a) {
        return testing::ExpectedStep{testing::PlanarObservation(d, 9, 9, /*clip=*/0),
                                     testing::PlanarReward(d, x_before, a, 6, delay, c, w, 0, 0.05),
                                     false};
      },
      [&](const mjData* d, int) {
        for (int i = 0; i < 9; ++i) fast += std::abs(d->qvel[i]) > 10.0;
      });
  EXPECT_EQ(terminations, 0);
  EXPECT_GT(fast, 0) << "the rollout should cover velocities beyond ±10 (left unclipped)";
}

TEST(HalfCheetah, DenseRewardObservationFromState) {
  CheckRolloutAgainstState("halfcheetah", false, 0, 0.1, 1000);
}
TEST(HalfCheetah, SparseIsPositionDelayAtZero) {
  CheckRolloutAgainstState("halfcheetah-sparse", true, 0.0, 0.1, 1000);
}

TEST(HalfCheetah, NeverTerminatesAndPaysNoAliveBonus) {  // §4.4, §4.5
  auto task = MakeMujocoTask("halfcheetah");
  DataPtr d = MakeData(task->model());
  float obs[17];
  const float a[6] = {0, 0, 0, 0, 0, 0};
  const double states[][2] = {{1, -5.0}, {1, 50.0}, {2, 3.14}, {2, -100.0}, {1, std::nan("")}};
  for (const auto& s : states) {
    mj_resetData(&task->model(), d.get());
    d->qpos[static_cast<int>(s[0])] = s[1];
    d->qvel[4] = 1000.0;
    const StepOutcome out = task->AfterStep(d.get(), PreStep{0.0}, a, obs);
    EXPECT_FALSE(out.terminated) << s[0] << " = " << s[1];
    EXPECT_EQ(out.reward, 0.0);  // no move, no action: no healthy term
    EXPECT_EQ(obs[8 + 4], 1000.0f);
  }
}

TEST(HalfCheetah, OptionsOverrideDelayAndControlWeight) {
  auto task = MakeMujocoTask("halfcheetah", {.delay = 0.5, .ctrl_cost_weight = 0.01});
  EXPECT_EQ(task->spec().reward_variant, "position-delay c=0.5 w=0.01");
  auto dense = MakeMujocoTask("halfcheetah", {.ctrl_cost_weight = 0.25});
  EXPECT_EQ(dense->spec().reward_variant, "dense healthy=0 forward=1 w=0.25");
  DataPtr d = MakeData(dense->model());
  mj_resetData(&dense->model(), d.get());
  d->qpos[0] = 0.1;
  float obs[17];
  const float a[6] = {1.0f, 0.0f, 0.0f, 0.0f, 0.0f, -1.0f};
  // (0.1 - 0)/0.05 - 0.25·2
  EXPECT_NEAR(dense->AfterStep(d.get(), PreStep{0.0}, a, obs).reward, 1.5, 1e-12);
}

// §4.6: qpos = qpos0 + U(±0.1) on all 9, qvel = 0.1·N(0, 1) on all 9.
TEST(HalfCheetah, ResetNoiseIsUniformPositionNormalVelocity) {
  constexpr int kResets = 4000;
  const testing::ResetNoise r = testing::MeasureResetNoise(
      *MakeMujocoTask("halfcheetah"), kResets, [](const mjData* d, const float* obs, double*) {
        for (int i = 0; i < 8; ++i) EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i + 1]));
        for (int i = 0; i < 9; ++i) EXPECT_EQ(obs[8 + i], static_cast<float>(d->qvel[i]));
      });
  EXPECT_LE(r.max_abs_qpos, 0.1);
  EXPECT_GT(r.max_abs_qpos, 0.099);
  EXPECT_GT(r.max_abs_qvel, 0.3);  // a normal's tail: ≈ 3.9σ is expected over 36000 draws
  testing::ExpectNoiseMoments(r, 0, 9, 0.2 * 0.2 / 12.0, kResets);
  testing::ExpectNoiseMoments(r, 9, 18, 0.1 * 0.1, kResets);
}

}  // namespace
}  // namespace pbac::vecenv
