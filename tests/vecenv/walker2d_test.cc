// Walker2d-v5 and its sparse variant against ../shared/spec/environments.md §3, §7, §14.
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

TEST(Walker2d, SpecAndModelDims) {
  auto task = MakeMujocoTask("walker2d");
  const TaskSpec& s = task->spec();
  testing::ExpectTaskFacts(*task, {.obs_dim = 17, .act_dim = 6, .action_scale = 1.0,
                                   .frame_skip = 4, .timestep = 0.002, .max_episode_steps = 1000,
                                   .post_step = PostStep::kNone, .nq = 9, .nv = 9, .nu = 6,
                                   .nbody = 8, .integrator = mjINT_RK4});
  EXPECT_EQ(s.reward_variant, "dense healthy=1 forward=1 w=0.001");
  const mjModel& m = task->model();
  const double qpos0[9] = {0, 1.25, 0, 0, 0, 0, 0, 0, 0};
  for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(m.qpos0[i], qpos0[i]) << i;
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(m.actuator_gear[6 * i], 100);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i], -1);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i + 1], 1);
  }
  EXPECT_EQ(MakeMujocoTask("walker2d-sparse")->spec().reward_variant, "position-delay c=0 w=0.001");
}

TEST(Walker2d, BodyMassesAndInertia) {  // §14.1
  auto task = MakeMujocoTask("walker2d");
  const mjModel& m = task->model();
  const char* names[] = {"torso", "thigh", "leg", "foot", "thigh_left", "leg_left", "foot_left"};
  const double masses[] = {3.665191, 4.057891, 2.781357, 3.166725, 4.057891, 2.781357, 3.166725};
  double total = 0;
  for (int i = 0; i < 7; ++i) {
    const int id = testing::BodyId(m, names[i]);
    EXPECT_EQ(id, i + 1) << names[i];  // body order fixes contact ordering
    EXPECT_NEAR(m.body_mass[id], masses[i], 1e-6) << names[i];
    total += m.body_mass[id];
  }
  EXPECT_NEAR(total, 23.677137, 1e-6);
  const int torso = testing::BodyId(m, "torso");  // same torso as Hopper
  EXPECT_NEAR(m.body_inertia[3 * torso + 0], 0.0692459, 1e-7);
  EXPECT_NEAR(m.body_inertia[3 * torso + 2], 0.00445059, 1e-8);
}

TEST(Walker2d, RolloutFingerprintMatchesOriginalModel) {  // §14.2, Σ cfrc_ext² needs rnePost
  auto task = MakeMujocoTask("walker2d");
  const auto f = testing::RunFingerprint(*task, -1, 0.0, /*rne_post=*/true);
  EXPECT_NEAR(f.qpos[0], -0.013513, 1e-6);
  EXPECT_NEAR(f.qpos[1], 1.272459, 1e-6);
  EXPECT_NEAR(f.qpos[2], 0.100083, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 2.350846, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 51.735866, 1e-6);
  EXPECT_NEAR(f.sum_cfrc_ext_sq, 18678.174, 18678.174 * 1e-6);
}

// The Gymnasium-v5 reward, observation and termination, recomputed from the state reached.
void CheckRolloutAgainstState(const char* id, bool delay, double c, double w, int steps) {
  int clipped = 0;
  const int terminations = testing::CheckStepsAgainstState(
      *MakeMujocoTask(id), steps, testing::QposX,
      [&](const mjData* d, double x_before, const float* a) {
        const double* q = d->qpos;
        const bool healthy = q[1] > 0.8 && q[1] < 2.0 && q[2] > -1.0 && q[2] < 1.0;
        return testing::ExpectedStep{
            testing::PlanarObservation(d, 9, 9, 10.0),
            testing::PlanarReward(d, x_before, a, 6, delay, c, w, healthy ? 1.0 : 0.0, 0.008),
            !healthy};
      },
      [&](const mjData* d, int) {
        for (int i = 0; i < 9; ++i) clipped += std::abs(d->qvel[i]) > 10.0;
      });
  EXPECT_GT(terminations, 2) << "the rollout should cover terminal steps";
  EXPECT_GT(clipped, 0) << "the rollout should cover clipped velocities";
}

TEST(Walker2d, DenseRewardObservationTerminationFromState) {
  CheckRolloutAgainstState("walker2d", false, 0, 1e-3, 1000);
}
TEST(Walker2d, SparseIsPositionDelayAtZero) {
  CheckRolloutAgainstState("walker2d-sparse", true, 0.0, 1e-3, 1000);
}

// Sets the standing state qpos0, then perturbs one coordinate and reads `terminated`.
bool TerminatedAt(const MujocoTask& task, int qpos_index, double qpos_value, int qvel_index = -1,
                  double qvel_value = 0) {
  DataPtr d = MakeData(task.model());
  mj_resetData(&task.model(), d.get());
  if (qpos_index >= 0) d->qpos[qpos_index] = qpos_value;
  if (qvel_index >= 0) d->qvel[qvel_index] = qvel_value;
  float obs[17];
  const float a[6] = {0, 0, 0, 0, 0, 0};
  return task.AfterStep(d.get(), PreStep{0.0}, a, obs).terminated;
}

TEST(Walker2d, TerminationBoundsAreStrict) {  // §3.5
  auto task = MakeMujocoTask("walker2d");
  EXPECT_FALSE(TerminatedAt(*task, -1, 0));
  EXPECT_TRUE(TerminatedAt(*task, 1, 0.8));  // z ∈ (0.8, 2.0) strict
  EXPECT_FALSE(TerminatedAt(*task, 1, std::nextafter(0.8, 1.0)));
  EXPECT_TRUE(TerminatedAt(*task, 1, 2.0));
  EXPECT_FALSE(TerminatedAt(*task, 1, std::nextafter(2.0, 0.0)));
  EXPECT_TRUE(TerminatedAt(*task, 2, 1.0));  // angle ∈ (−1, 1) strict
  EXPECT_TRUE(TerminatedAt(*task, 2, -1.0));
  EXPECT_FALSE(TerminatedAt(*task, 2, std::nextafter(1.0, 0.0)));
  EXPECT_FALSE(TerminatedAt(*task, 2, std::nextafter(-1.0, 0.0)));
  EXPECT_TRUE(TerminatedAt(*task, 1, std::nan("")));
  // v5 has no state-range test: other joints and velocities never terminate.
  EXPECT_FALSE(TerminatedAt(*task, 0, 500.0));
  EXPECT_FALSE(TerminatedAt(*task, 3, 1000.0));
  EXPECT_FALSE(TerminatedAt(*task, -1, 0, 0, 1000.0));
  EXPECT_FALSE(TerminatedAt(*task, -1, 0, 8, -1000.0));
}

TEST(Walker2d, ObservationClipsVelocitiesOnly) {
  auto task = MakeMujocoTask("walker2d");
  DataPtr d = MakeData(task->model());
  mj_resetData(&task->model(), d.get());
  d->qpos[4] = -25.0;
  d->qvel[0] = 12.5;
  d->qvel[8] = -40.0;
  d->qvel[3] = 9.5;
  float obs[17];
  const float a[6] = {0, 0, 0, 0, 0, 0};
  task->AfterStep(d.get(), PreStep{0.0}, a, obs);
  EXPECT_EQ(obs[3], -25.0f);  // qpos[4]
  EXPECT_EQ(obs[8], 10.0f);   // qvel[0]
  EXPECT_EQ(obs[11], 9.5f);   // qvel[3]
  EXPECT_EQ(obs[16], -10.0f); // qvel[8]
}

TEST(Walker2d, OptionsOverrideDelayAndControlWeight) {
  auto task = MakeMujocoTask("walker2d", {.delay = 0.5, .ctrl_cost_weight = 0.1});
  EXPECT_EQ(task->spec().reward_variant, "position-delay c=0.5 w=0.1");
  auto dense = MakeMujocoTask("walker2d", {.ctrl_cost_weight = 0.25});
  EXPECT_EQ(dense->spec().reward_variant, "dense healthy=1 forward=1 w=0.25");
  DataPtr d = MakeData(dense->model());
  mj_resetData(&dense->model(), d.get());
  float obs[17];
  const float a[6] = {1.0f, 0.0f, 0.0f, 0.0f, 0.0f, -1.0f};
  // healthy at qpos0: 1 + (0 - 0)/dt - 0.25·2
  EXPECT_NEAR(dense->AfterStep(d.get(), PreStep{0.0}, a, obs).reward, 0.5, 1e-12);
}

TEST(Walker2d, ResetNoiseIsUniformWithinBounds) {  // §3.6: U(±0.005) on all of qpos and qvel
  constexpr int kResets = 4000;
  const testing::ResetNoise r = testing::MeasureResetNoise(
      *MakeMujocoTask("walker2d"), kResets, [](const mjData* d, const float* obs, double*) {
        for (int i = 0; i < 8; ++i) EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i + 1]));
        for (int i = 0; i < 9; ++i) EXPECT_EQ(obs[8 + i], static_cast<float>(d->qvel[i]));
      });
  EXPECT_LE(std::max(r.max_abs_qpos, r.max_abs_qvel), 0.005);
  EXPECT_GT(std::max(r.max_abs_qpos, r.max_abs_qvel), 0.0049);
  testing::ExpectNoiseMoments(r, 0, 18, 0.01 * 0.01 / 12.0, kResets);  // of U(-0.005, 0.005)
}

}  // namespace
}  // namespace pbac::vecenv
