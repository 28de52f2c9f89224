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
  EXPECT_EQ(s.obs_dim, 17);
  EXPECT_EQ(s.act_dim, 6);
  EXPECT_EQ(s.frame_skip, 4);
  EXPECT_DOUBLE_EQ(s.timestep, 0.002);
  EXPECT_DOUBLE_EQ(s.dt(), 0.008);
  EXPECT_EQ(s.max_episode_steps, 1000);
  EXPECT_EQ(s.post_step, PostStep::kNone);
  EXPECT_EQ(s.reward_variant, "dense healthy=1 forward=1 w=0.001");
  const mjModel& m = task->model();
  EXPECT_EQ(m.nq, 9);
  EXPECT_EQ(m.nv, 9);
  EXPECT_EQ(m.nu, 6);
  EXPECT_EQ(m.nbody, 8);
  EXPECT_EQ(m.opt.integrator, mjINT_RK4);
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

// The Gymnasium-v5 reward and observation, recomputed here from the logged MuJoCo state.
struct Expected {
  std::vector<float> obs;
  double reward;
  bool terminated;
};

Expected WalkerFromState(const mjData* d, double x_before, const float* a, bool delay, double c,
                         double w) {
  Expected e;
  const double* q = d->qpos;
  const double* v = d->qvel;
  for (int i = 1; i < 9; ++i) e.obs.push_back(static_cast<float>(q[i]));
  for (int i = 0; i < 9; ++i) e.obs.push_back(static_cast<float>(std::clamp(v[i], -10.0, 10.0)));
  const bool healthy = q[1] > 0.8 && q[1] < 2.0 && q[2] > -1.0 && q[2] < 1.0;
  double sum_sq = 0;
  for (int i = 0; i < 6; ++i) sum_sq += double{a[i]} * a[i];
  const double ctrl = w * sum_sq;
  e.reward = delay ? (q[0] >= c ? v[0] : 0.0) - ctrl
                   : (healthy ? 1.0 : 0.0) + (q[0] - x_before) / 0.008 - ctrl;
  e.terminated = !healthy;
  return e;
}

void CheckRolloutAgainstState(const char* id, bool delay, double c, double w, int steps) {
  auto task = MakeMujocoTask(id);
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  core::RngStream reset_rng(7, core::StreamPurpose::kTest, 0);
  core::RngStream action_rng(7, core::StreamPurpose::kTest, 1);
  std::vector<float> obs(17);
  env->Reset(reset_rng, obs.data());
  int terminations = 0, clipped = 0;
  for (int t = 0; t < steps; ++t) {
    float a[6];
    for (float& x : a) x = static_cast<float>(action_rng.Uniform(-1, 1));
    const double x_before = d->qpos[0];
    const StepOutcome out = env->Step(a, obs.data());
    ASSERT_FALSE(out.physics_fault);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(d->ctrl[i], double{a[i]});
    for (int i = 0; i < 9; ++i) clipped += std::abs(d->qvel[i]) > 10.0;
    const Expected e = WalkerFromState(d, x_before, a, delay, c, w);
    EXPECT_NEAR(out.reward, e.reward, 1e-9 * (1 + std::abs(e.reward))) << "step " << t;
    EXPECT_EQ(out.terminated, e.terminated) << "step " << t;
    for (int i = 0; i < 17; ++i) EXPECT_EQ(obs[i], e.obs[i]) << "step " << t << " obs " << i;
    if (out.terminated) {
      ++terminations;
      env->Reset(reset_rng, obs.data());
    }
  }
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
  auto task = MakeMujocoTask("walker2d");
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  const mjModel& m = task->model();
  core::RngStream rng(3, core::StreamPurpose::kTest, 0);
  constexpr int kResets = 4000;
  double sum[18] = {}, sum_sq[18] = {}, max_abs = 0;
  float obs[17];
  for (int r = 0; r < kResets; ++r) {
    env->Reset(rng, obs);
    EXPECT_EQ(d->time, 0.0);
    for (int i = 0; i < 18; ++i) {
      const double noise = i < 9 ? d->qpos[i] - m.qpos0[i] : d->qvel[i - 9];
      sum[i] += noise;
      sum_sq[i] += noise * noise;
      max_abs = std::max(max_abs, std::abs(noise));
    }
    for (int i = 0; i < 8; ++i) EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i + 1]));
    for (int i = 0; i < 9; ++i) EXPECT_EQ(obs[8 + i], static_cast<float>(d->qvel[i]));
  }
  EXPECT_LE(max_abs, 0.005);
  EXPECT_GT(max_abs, 0.0049);
  const double variance = 0.01 * 0.01 / 12.0;  // of U(-0.005, 0.005)
  for (int i = 0; i < 18; ++i) {
    const double mean = sum[i] / kResets;
    EXPECT_NEAR(mean, 0.0, 5 * std::sqrt(variance / kResets)) << i;
    EXPECT_NEAR(sum_sq[i] / kResets - mean * mean, variance, 0.1 * variance) << i;
  }
}

}  // namespace
}  // namespace pbac::vecenv
