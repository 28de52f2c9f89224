// Hopper-v5 and its delay variants against ../shared/spec/environments.md §2, §7, §14.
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

TEST(Hopper, SpecAndModelDims) {
  auto task = MakeMujocoTask("hopper");
  testing::ExpectTaskFacts(*task, {.obs_dim = 11, .act_dim = 3, .action_scale = 1.0,
                                   .frame_skip = 4, .timestep = 0.002, .max_episode_steps = 1000,
                                   .post_step = PostStep::kNone, .nq = 6, .nv = 6, .nu = 3,
                                   .nbody = 5, .integrator = mjINT_RK4});
  const mjModel& m = task->model();
  const double qpos0[6] = {0, 1.25, 0, 0, 0, 0};
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(m.qpos0[i], qpos0[i]) << i;
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(m.actuator_gear[6 * i], 200);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i], -1);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i + 1], 1);
  }
}

TEST(Hopper, BodyMassesAndInertia) {  // §14.1
  auto task = MakeMujocoTask("hopper");
  const mjModel& m = task->model();
  const char* names[] = {"torso", "thigh", "leg", "foot"};
  const double masses[] = {3.665191, 4.057891, 2.781357, 5.315575};
  double total = 0;
  for (int i = 0; i < 4; ++i) {
    const int id = testing::BodyId(m, names[i]);
    EXPECT_NEAR(m.body_mass[id], masses[i], 1e-6) << names[i];
    total += m.body_mass[id];
  }
  EXPECT_NEAR(total, 15.820013, 1e-6);
  const int torso = testing::BodyId(m, "torso");
  EXPECT_NEAR(m.body_inertia[3 * torso + 0], 0.0692459, 1e-7);
  EXPECT_NEAR(m.body_inertia[3 * torso + 1], 0.0692459, 1e-7);
  EXPECT_NEAR(m.body_inertia[3 * torso + 2], 0.00445059, 1e-8);
}

TEST(Hopper, RolloutFingerprintMatchesOriginalModel) {  // §14.2, Σ cfrc_ext² needs rnePost
  auto task = MakeMujocoTask("hopper");
  const auto f = testing::RunFingerprint(*task, -1, 0.0, /*rne_post=*/true);
  EXPECT_NEAR(f.qpos[0], -0.024634, 1e-6);
  EXPECT_NEAR(f.qpos[1], 1.250467, 1e-6);
  EXPECT_NEAR(f.qpos[2], -0.038279, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 1.631206, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 10.503962, 1e-6);
  EXPECT_NEAR(f.sum_cfrc_ext_sq, 285520.478, 285520.478 * 1e-6);
}

// The Gymnasium-v5 reward, observation and termination, recomputed from the state reached.
void CheckRolloutAgainstState(const char* id, bool delay, double c, double w, int steps) {
  const int terminations = testing::CheckStepsAgainstState(
      *MakeMujocoTask(id), steps, testing::QposX,
      [&](const mjData* d, double x_before, const float* a) {
        const double* q = d->qpos;
        const double* v = d->qvel;
        bool healthy = q[1] > 0.7 && q[2] > -0.2 && q[2] < 0.2;
        for (int i = 2; i < 6; ++i) healthy = healthy && q[i] > -100 && q[i] < 100;
        for (int i = 0; i < 6; ++i) healthy = healthy && v[i] > -100 && v[i] < 100;
        return testing::ExpectedStep{
            testing::PlanarObservation(d, 6, 6, 10.0),
            testing::PlanarReward(d, x_before, a, 3, delay, c, w, healthy ? 1.0 : 0.0, 0.008),
            !healthy};
      },
      [](const mjData*, int) {});
  EXPECT_GT(terminations, 3) << "the rollout should cover terminal steps";
}

TEST(Hopper, DenseRewardObservationTerminationFromState) {
  CheckRolloutAgainstState("hopper", false, 0, 1e-3, 600);
}
TEST(Hopper, SparseIsPositionDelayAtZero) {
  CheckRolloutAgainstState("hopper-sparse", true, 0.0, 1e-3, 600);
}
TEST(Hopper, VerySparseIsPositionDelayAtOne) {
  CheckRolloutAgainstState("hopper-verysparse", true, 1.0, 1e-3, 600);
}

// Sets a healthy standing state, then perturbs one coordinate and reads `terminated`.
bool TerminatedAt(const MujocoTask& task, int qpos_index, double qpos_value, int qvel_index = -1,
                  double qvel_value = 0) {
  DataPtr d = MakeData(task.model());
  mj_resetData(&task.model(), d.get());
  if (qpos_index >= 0) d->qpos[qpos_index] = qpos_value;
  if (qvel_index >= 0) d->qvel[qvel_index] = qvel_value;
  float obs[11];
  const float a[3] = {0, 0, 0};
  return task.AfterStep(d.get(), PreStep{0.0}, a, obs).terminated;
}

TEST(Hopper, TerminationBoundsAreStrict) {  // §2.5
  auto task = MakeMujocoTask("hopper");
  EXPECT_FALSE(TerminatedAt(*task, -1, 0));
  EXPECT_TRUE(TerminatedAt(*task, 1, 0.7));                        // z > 0.7 strict
  EXPECT_FALSE(TerminatedAt(*task, 1, std::nextafter(0.7, 1.0)));
  EXPECT_FALSE(TerminatedAt(*task, 1, 1e6));                      // no upper z bound
  EXPECT_TRUE(TerminatedAt(*task, 2, 0.2));                        // |angle| < 0.2 strict
  EXPECT_TRUE(TerminatedAt(*task, 2, -0.2));
  EXPECT_FALSE(TerminatedAt(*task, 2, std::nextafter(0.2, 0.0)));
  EXPECT_FALSE(TerminatedAt(*task, 2, std::nextafter(-0.2, 0.0)));
  EXPECT_TRUE(TerminatedAt(*task, 3, 100.0));                      // |qpos[2:]| < 100
  EXPECT_FALSE(TerminatedAt(*task, 3, std::nextafter(100.0, 0.0)));
  EXPECT_FALSE(TerminatedAt(*task, 0, 500.0));                     // rootx is not checked
  EXPECT_TRUE(TerminatedAt(*task, -1, 0, 0, 100.0));               // |qvel| < 100 (unclipped)
  EXPECT_TRUE(TerminatedAt(*task, -1, 0, 5, -100.0));
  EXPECT_FALSE(TerminatedAt(*task, -1, 0, 5, 99.0));
}

TEST(Hopper, PositionDelayGateIsInclusive) {  // §7.1: 1[qpos[0] >= c]·qvel[0] − w·Σa²
  auto task = MakeMujocoTask("hopper-verysparse");
  DataPtr d = MakeData(task->model());
  mj_resetData(&task->model(), d.get());
  d->qvel[0] = 2.5;
  float obs[11];
  const float a[3] = {0.5f, -1.0f, 0.0f};
  const double ctrl = 1e-3 * (0.25 + 1.0);
  d->qpos[0] = 1.0;
  EXPECT_NEAR(task->AfterStep(d.get(), PreStep{0.0}, a, obs).reward, 2.5 - ctrl, 1e-12);
  d->qpos[0] = std::nextafter(1.0, 0.0);
  EXPECT_NEAR(task->AfterStep(d.get(), PreStep{0.0}, a, obs).reward, -ctrl, 1e-12);
  d->qvel[0] = -3.0;  // once past c, backward motion is penalised
  d->qpos[0] = 1.5;
  EXPECT_NEAR(task->AfterStep(d.get(), PreStep{0.0}, a, obs).reward, -3.0 - ctrl, 1e-12);
}

TEST(Hopper, OptionsOverrideDelayAndControlWeight) {
  auto task = MakeMujocoTask("hopper", {.delay = 0.5, .ctrl_cost_weight = 0.1});
  EXPECT_EQ(task->spec().reward_variant, "position-delay c=0.5 w=0.1");
  auto dense = MakeMujocoTask("hopper", {.ctrl_cost_weight = 0.25});
  EXPECT_EQ(dense->spec().reward_variant, "dense healthy=1 forward=1 w=0.25");
  DataPtr d = MakeData(dense->model());
  mj_resetData(&dense->model(), d.get());
  float obs[11];
  const float a[3] = {1.0f, 0.0f, 0.0f};
  // healthy at qpos0: 1 + (0 - 0)/dt - 0.25·1
  EXPECT_NEAR(dense->AfterStep(d.get(), PreStep{0.0}, a, obs).reward, 0.75, 1e-12);
}

TEST(Hopper, ResetNoiseIsUniformWithinBounds) {  // §2.6: U(±0.005) on all of qpos and qvel
  constexpr int kResets = 4000;
  const testing::ResetNoise r = testing::MeasureResetNoise(
      *MakeMujocoTask("hopper"), kResets, [](const mjData* d, const float* obs, double*) {
        for (int i = 0; i < 5; ++i) EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i + 1]));
      });
  EXPECT_LE(std::max(r.max_abs_qpos, r.max_abs_qvel), 0.005);
  EXPECT_GT(std::max(r.max_abs_qpos, r.max_abs_qvel), 0.0049);
  testing::ExpectNoiseMoments(r, 0, 12, 0.01 * 0.01 / 12.0, kResets);  // of U(-0.005, 0.005)
}

}  // namespace
}  // namespace pbac::vecenv
