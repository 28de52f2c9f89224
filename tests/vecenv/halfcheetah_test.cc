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
  EXPECT_EQ(s.obs_dim, 17);
  EXPECT_EQ(s.act_dim, 6);
  EXPECT_EQ(s.frame_skip, 5);
  EXPECT_DOUBLE_EQ(s.timestep, 0.01);
  EXPECT_DOUBLE_EQ(s.dt(), 0.05);
  EXPECT_EQ(s.max_episode_steps, 1000);
  EXPECT_EQ(s.post_step, PostStep::kNone);
  EXPECT_EQ(s.reward_variant, "dense healthy=0 forward=1 w=0.1");
  const mjModel& m = task->model();
  EXPECT_EQ(m.nq, 9);
  EXPECT_EQ(m.nv, 9);
  EXPECT_EQ(m.nu, 6);
  EXPECT_EQ(m.nbody, 8);
  EXPECT_EQ(m.opt.integrator, mjINT_EULER);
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

// The Gymnasium-v5 reward and observation, recomputed here from the logged MuJoCo state.
struct Expected {
  std::vector<float> obs;
  double reward;
};

Expected CheetahFromState(const mjData* d, double x_before, const float* a, bool delay, double c,
                          double w) {
  Expected e;
  const double* q = d->qpos;
  const double* v = d->qvel;
  for (int i = 1; i < 9; ++i) e.obs.push_back(static_cast<float>(q[i]));
  for (int i = 0; i < 9; ++i) e.obs.push_back(static_cast<float>(v[i]));  // not clipped
  double sum_sq = 0;
  for (int i = 0; i < 6; ++i) sum_sq += double{a[i]} * a[i];
  const double ctrl = w * sum_sq;
  e.reward = delay ? (q[0] >= c ? v[0] : 0.0) - ctrl : (q[0] - x_before) / 0.05 - ctrl;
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
  int fast = 0;
  for (int t = 0; t < steps; ++t) {
    float a[6];
    for (float& x : a) x = static_cast<float>(action_rng.Uniform(-1, 1));
    const double x_before = d->qpos[0];
    const StepOutcome out = env->Step(a, obs.data());
    ASSERT_FALSE(out.physics_fault);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(d->ctrl[i], double{a[i]});
    for (int i = 0; i < 9; ++i) fast += std::abs(d->qvel[i]) > 10.0;
    const Expected e = CheetahFromState(d, x_before, a, delay, c, w);
    EXPECT_NEAR(out.reward, e.reward, 1e-9 * (1 + std::abs(e.reward))) << "step " << t;
    EXPECT_FALSE(out.terminated) << "step " << t;  // HalfCheetah never terminates
    for (int i = 0; i < 17; ++i) EXPECT_EQ(obs[i], e.obs[i]) << "step " << t << " obs " << i;
  }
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
  auto task = MakeMujocoTask("halfcheetah");
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  const mjModel& m = task->model();
  core::RngStream rng(3, core::StreamPurpose::kTest, 0);
  constexpr int kResets = 4000;
  double sum[18] = {}, sum_sq[18] = {}, max_abs_pos = 0, max_abs_vel = 0;
  float obs[17];
  for (int r = 0; r < kResets; ++r) {
    env->Reset(rng, obs);
    EXPECT_EQ(d->time, 0.0);
    for (int i = 0; i < 18; ++i) {
      const double noise = i < 9 ? d->qpos[i] - m.qpos0[i] : d->qvel[i - 9];
      sum[i] += noise;
      sum_sq[i] += noise * noise;
      double& max_abs = i < 9 ? max_abs_pos : max_abs_vel;
      max_abs = std::max(max_abs, std::abs(noise));
    }
    for (int i = 0; i < 8; ++i) EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i + 1]));
    for (int i = 0; i < 9; ++i) EXPECT_EQ(obs[8 + i], static_cast<float>(d->qvel[i]));
  }
  EXPECT_LE(max_abs_pos, 0.1);
  EXPECT_GT(max_abs_pos, 0.099);
  EXPECT_GT(max_abs_vel, 0.3);  // a normal's tail: ≈ 3.9σ is expected over 36000 draws
  for (int i = 0; i < 18; ++i) {
    const double variance = i < 9 ? 0.2 * 0.2 / 12.0 : 0.1 * 0.1;
    const double mean = sum[i] / kResets;
    EXPECT_NEAR(mean, 0.0, 5 * std::sqrt(variance / kResets)) << i;
    EXPECT_NEAR(sum_sq[i] / kResets - mean * mean, variance, 0.1 * variance) << i;
  }
}

}  // namespace
}  // namespace pbac::vecenv
