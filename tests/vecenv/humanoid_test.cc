// Humanoid-v5 and its sparse / very-sparse variants against ../shared/spec/environments.md §6, §7,
// §13.2.1, §14.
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

constexpr int kObs = 348;
constexpr int kAct = 17;

TEST(Humanoid, SpecAndModelDims) {
  auto task = MakeMujocoTask("humanoid");
  const TaskSpec& s = task->spec();
  testing::ExpectTaskFacts(*task, {.obs_dim = kObs, .act_dim = kAct, .action_scale = 0.4,
                                   .frame_skip = 5, .timestep = 0.003, .max_episode_steps = 1000,
                                   .post_step = PostStep::kRnePostConstraint, .nq = 24, .nv = 23,
                                   .nu = 17, .nbody = 14, .integrator = mjINT_RK4});
  EXPECT_EQ(s.reward_variant, "dense healthy=5 forward=1.25 w=0.1 on-ctrl contact=5e-07 cap=10");
  const mjModel& m = task->model();
  EXPECT_EQ(m.ntendon, 2);
  EXPECT_EQ(m.opt.solver, mjSOL_PGS);
  EXPECT_EQ(m.opt.iterations, 50);
  for (int i = 0; i < 24; ++i) {
    EXPECT_DOUBLE_EQ(m.qpos0[i], i == 2 ? 1.4 : (i == 3 ? 1.0 : 0.0)) << i;
  }
  // Actuator order: abdomen_y before abdomen_z (differs from the joint order).
  const char* actuated[kAct] = {"abdomen_y", "abdomen_z", "abdomen_x", "right_hip_x", "right_hip_z",
                                "right_hip_y", "right_knee", "left_hip_x", "left_hip_z",
                                "left_hip_y", "left_knee", "right_shoulder1", "right_shoulder2",
                                "right_elbow", "left_shoulder1", "left_shoulder2", "left_elbow"};
  const double gear[kAct] = {100, 100, 100, 100, 100, 300, 200, 100, 100, 300, 200,
                             25, 25, 25, 25, 25, 25};
  for (int i = 0; i < kAct; ++i) {
    EXPECT_EQ(m.actuator_trnid[2 * i], mj_name2id(&m, mjOBJ_JOINT, actuated[i])) << i;
    EXPECT_EQ(m.actuator_gear[6 * i], gear[i]) << i;
    EXPECT_EQ(m.actuator_ctrlrange[2 * i], -0.4);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i + 1], 0.4);
  }
  EXPECT_EQ(MakeMujocoTask("humanoid-sparse")->spec().reward_variant, "position-delay c=0 w=0.1");
  EXPECT_EQ(MakeMujocoTask("humanoid-verysparse")->spec().reward_variant,
            "position-delay c=1 w=0.1");
}

TEST(Humanoid, BodyMassesAndTorsoInertia) {  // §14.1
  auto task = MakeMujocoTask("humanoid");
  const mjModel& m = task->model();
  const char* names[13] = {"torso", "lwaist", "pelvis", "right_thigh", "right_shin", "right_foot",
                           "left_thigh", "left_shin", "left_foot", "right_upper_arm",
                           "right_lower_arm", "left_upper_arm", "left_lower_arm"};
  const double mass[13] = {8.907462, 2.261947, 6.616194, 4.751751, 2.755696, 1.767146, 4.751751,
                           2.755696, 1.767146, 1.661080, 1.229540, 1.661080, 1.229540};
  double total = 0;
  for (int i = 0; i < 13; ++i) {
    EXPECT_EQ(testing::BodyId(m, names[i]), i + 1) << names[i];  // fixes the obs layout
    EXPECT_NEAR(m.body_mass[i + 1], mass[i], 1e-6) << names[i];
    total += m.body_mass[i + 1];
  }
  EXPECT_EQ(m.body_mass[0], 0.0);
  EXPECT_NEAR(total, 42.116030, 1e-6);
  EXPECT_NEAR(m.body_inertia[3], 0.173242, 1e-6);
  EXPECT_NEAR(m.body_inertia[4], 0.15401, 1e-6);
  EXPECT_NEAR(m.body_inertia[5], 0.0411192, 1e-6);
}

TEST(Humanoid, RolloutFingerprintMatchesOriginalModel) {  // §14.2
  auto task = MakeMujocoTask("humanoid");
  const auto f = testing::RunFingerprint(*task, -1, 0.0, /*rne_post=*/true);
  EXPECT_NEAR(f.qpos[0], -0.038865, 1e-6);
  EXPECT_NEAR(f.qpos[1], -0.033030, 1e-6);
  EXPECT_NEAR(f.qpos[2], 1.148178, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 15.196981, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 78.672486, 1e-6);
  EXPECT_NEAR(f.sum_cfrc_ext_sq, 56.2698, 1e-4);
}

double ComX(const mjModel& m, const mjData* d) {
  double mass = 0, x = 0;
  for (int b = 0; b < m.nbody; ++b) {
    mass += m.body_mass[b];
    x += m.body_mass[b] * d->xipos[3 * b];
  }
  return x / mass;
}

// The Gymnasium-v5 reward, observation and termination, recomputed from the state reached;
// contact_cost_raw gets the uncapped contact cost.
testing::ExpectedStep HumanoidFromState(const mjModel& m, const mjData* d, double com_before,
                                        const float* a, bool delay, double c, double w,
                                        double* contact_cost_raw) {
  testing::ExpectedStep e;
  const double* q = d->qpos;
  const double* v = d->qvel;
  for (int i = 2; i < 24; ++i) e.obs.push_back(static_cast<float>(q[i]));
  for (int i = 0; i < 23; ++i) e.obs.push_back(static_cast<float>(v[i]));
  for (int b = 1; b < 14; ++b) {
    for (int j = 0; j < 10; ++j) e.obs.push_back(static_cast<float>(d->cinert[10 * b + j]));
  }
  for (int b = 1; b < 14; ++b) {
    for (int j = 0; j < 6; ++j) e.obs.push_back(static_cast<float>(d->cvel[6 * b + j]));
  }
  for (int i = 6; i < 23; ++i) e.obs.push_back(static_cast<float>(d->qfrc_actuator[i]));
  for (int b = 1; b < 14; ++b) {
    for (int j = 0; j < 6; ++j) e.obs.push_back(static_cast<float>(d->cfrc_ext[6 * b + j]));
  }
  const bool healthy = q[2] > 1.0 && q[2] < 2.0;
  double act_sq = 0, ctrl_sq = 0, contact = 0;
  for (int i = 0; i < kAct; ++i) {
    act_sq += double{a[i]} * a[i];
    const double ctrl = 0.4 * a[i];
    ctrl_sq += ctrl * ctrl;
  }
  for (int i = 0; i < 6 * 14; ++i) contact += d->cfrc_ext[i] * d->cfrc_ext[i];
  *contact_cost_raw = 5e-7 * contact;
  e.reward = delay ? (q[0] >= c ? v[0] : 0.0) - w * act_sq
                   : (healthy ? 5.0 : 0.0) + 1.25 * (ComX(m, d) - com_before) / 0.015 -
                         w * ctrl_sq - std::min(*contact_cost_raw, 10.0);
  e.terminated = !healthy;
  return e;
}

struct RolloutStats {
  int contact_steps = 0, capped = 0, gated = 0, terminations = 0;
};

RolloutStats CheckRolloutAgainstState(const char* id, bool delay, double c, double w, int steps) {
  const auto task = MakeMujocoTask(id);
  const mjModel& m = task->model();
  RolloutStats s;
  int stage_offsets = 0;
  s.terminations = testing::CheckStepsAgainstState(
      *task, steps, [&](const mjData* d) { return ComX(m, d); },
      [&](const mjData* d, double com_before, const float* a) {
        double contact_cost_raw = 0;
        testing::ExpectedStep e =
            HumanoidFromState(m, d, com_before, a, delay, c, w, &contact_cost_raw);
        s.contact_steps += contact_cost_raw > 0;
        s.capped += contact_cost_raw > 10.0;
        return e;
      },
      [&](const mjData* d, int) {
        for (int j = 0; j < 6; ++j) EXPECT_EQ(d->cfrc_ext[j], 0.0) << "world row";
        stage_offsets += d->xpos[3] != d->qpos[0];  // RK4 last-stage kinematics, no extra forward
        s.gated += d->qpos[0] >= c;
      },
      /*reset_every=*/250);
  EXPECT_GT(s.contact_steps, steps / 10) << "the rollout should cover contact forces";
  EXPECT_GT(stage_offsets, 0) << "xpos should be the RK4 stage kinematics, not the final state";
  EXPECT_GT(s.terminations, 0) << "random actions should make the humanoid fall";
  return s;
}

TEST(Humanoid, DenseRewardObservationTerminationFromState) {
  const RolloutStats s = CheckRolloutAgainstState("humanoid", false, 0, 0.1, 1000);
  // Random-action contacts stay far below the cap (Σ cfrc_ext² > 2e7 would be needed); the capped
  // branch is covered by ContactCostIsCappedAtTenAndObservationUnclipped on an injected state.
  EXPECT_EQ(s.capped, 0);
}
TEST(Humanoid, SparseIsPositionDelayAtZeroOnTheAgentAction) {
  const RolloutStats s = CheckRolloutAgainstState("humanoid-sparse", true, 0.0, 0.1, 1000);
  EXPECT_GT(s.gated, 0);
  EXPECT_LT(s.gated, 1000);
}
TEST(Humanoid, VerySparseIsPositionDelayAtOne) {
  CheckRolloutAgainstState("humanoid-verysparse", true, 1.0, 0.1, 500);
}

TEST(Humanoid, ContactCostIsCappedAtTenAndObservationUnclipped) {
  auto task = MakeMujocoTask("humanoid");
  DataPtr d = MakeData(task->model());
  mj_resetData(&task->model(), d.get());
  mj_forward(&task->model(), d.get());
  const double com = ComX(task->model(), d.get());
  float obs[kObs];
  const float a[kAct] = {};
  // qpos0 is healthy (z = 1.4), no motion, ctrl 0: reward 5 − contact cost.
  d->cfrc_ext[6 * 5 + 5] = 2000.0;  // 5e-7·4e6 = 2
  double r = task->AfterStep(d.get(), PreStep{com}, a, obs).reward;
  EXPECT_NEAR(r, 5.0 - 2.0, 1e-12);
  EXPECT_EQ(obs[22 + 23 + 130 + 78 + 17 + 6 * 4 + 5], 2000.0f);  // cfrc_ext not clipped
  d->cfrc_ext[6 * 13 + 0] = -1e5;  // 5e-7·(4e6 + 1e10) > 10
  r = task->AfterStep(d.get(), PreStep{com}, a, obs).reward;
  EXPECT_NEAR(r, 5.0 - 10.0, 1e-12);
  EXPECT_EQ(obs[kObs - 6], -1e5f);
  auto sparse = MakeMujocoTask("humanoid-sparse");
  const float a1[kAct] = {1.0f, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, -1.0f};
  r = sparse->AfterStep(d.get(), PreStep{com}, a1, obs).reward;
  EXPECT_NEAR(r, 0.0 - 0.1 * 2, 1e-12);  // no contact cost; w on the agent action
}

bool TerminatedAt(const MujocoTask& task, double z) {
  DataPtr d = MakeData(task.model());
  mj_resetData(&task.model(), d.get());
  d->qpos[2] = z;
  float obs[kObs];
  const float a[kAct] = {};
  return task.AfterStep(d.get(), PreStep{0.0}, a, obs).terminated;
}

TEST(Humanoid, TerminationBoundsAreStrict) {  // §6.5
  auto task = MakeMujocoTask("humanoid");
  EXPECT_FALSE(TerminatedAt(*task, 1.4));
  EXPECT_TRUE(TerminatedAt(*task, 1.0));
  EXPECT_FALSE(TerminatedAt(*task, std::nextafter(1.0, 2.0)));
  EXPECT_TRUE(TerminatedAt(*task, 2.0));
  EXPECT_FALSE(TerminatedAt(*task, std::nextafter(2.0, 1.0)));
  EXPECT_TRUE(TerminatedAt(*task, std::nan("")));
  EXPECT_TRUE(TerminatedAt(*task, 0.5));
}

TEST(Humanoid, ResetObservationKeepsTheSampledQuaternion) {  // §13.2.1 faithful option
  auto task = MakeMujocoTask("humanoid");
  const mjModel& m = task->model();
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  core::RngStream rng(11, core::StreamPurpose::kTest, 0);
  core::RngStream replay(11, core::StreamPurpose::kTest, 0);
  float obs[kObs];
  for (int r = 0; r < 20; ++r) {
    env->Reset(rng, obs);
    double sampled[24], sampled_v[23];
    for (int i = 0; i < 24; ++i) sampled[i] = m.qpos0[i] + replay.Uniform(-0.01, 0.01);
    for (int i = 0; i < 23; ++i) sampled_v[i] = replay.Uniform(-0.01, 0.01);
    double norm_obs = 0, norm_data = 0;
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(obs[1 + i], static_cast<float>(sampled[3 + i])) << "reset " << r;
      norm_obs += double{obs[1 + i]} * obs[1 + i];
      norm_data += d->qpos[3 + i] * d->qpos[3 + i];
    }
    EXPECT_GT(std::abs(norm_obs - 1.0), 1e-6);  // un-normalised, as on MuJoCo >= 3.2
    EXPECT_NEAR(norm_data, 1.0, 1e-12);         // 2.2.2 normalises qpos in place; physics same
    for (int i = 0; i < 24; ++i) {
      if (i < 3 || i >= 7) {
        EXPECT_EQ(d->qpos[i], sampled[i]);
      }
    }
    for (int i = 0; i < 23; ++i) EXPECT_EQ(d->qvel[i], sampled_v[i]);
    EXPECT_EQ(obs[0], static_cast<float>(d->qpos[2]));
    for (int i = 5; i < 22; ++i) EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i + 2]));
    for (int i = 0; i < 23; ++i) EXPECT_EQ(obs[22 + i], static_cast<float>(d->qvel[i]));
    for (int i = 0; i < 130; ++i) EXPECT_EQ(obs[45 + i], static_cast<float>(d->cinert[10 + i]));
    for (int i = 0; i < 78; ++i) EXPECT_EQ(obs[175 + i], static_cast<float>(d->cvel[6 + i]));
    for (int i = 253; i < kObs; ++i) EXPECT_EQ(obs[i], 0.0f) << "ctrl 0, no rnePost on reset";
  }
}

TEST(Humanoid, ResetNoiseBounds) {  // §6.6: U(±0.01) on all 24 qpos and all 23 qvel
  auto task = MakeMujocoTask("humanoid");
  const mjModel& m = task->model();
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  core::RngStream rng(3, core::StreamPurpose::kTest, 0);
  constexpr int kResets = 4000;
  double sum[47] = {}, sum_sq[47] = {}, max_abs = 0;
  float obs[kObs];
  for (int r = 0; r < kResets; ++r) {
    env->Reset(rng, obs);
    EXPECT_EQ(d->time, 0.0);
    for (int i = 0; i < 47; ++i) {
      double noise;
      if (i >= 24) {
        noise = d->qvel[i - 24];
      } else if (i >= 3 && i < 7) {
        noise = double{obs[i - 2]} - m.qpos0[i];  // the sampled quaternion, from the obs
      } else {
        noise = d->qpos[i] - m.qpos0[i];
      }
      max_abs = std::max(max_abs, std::abs(noise));
      sum[i] += noise;
      sum_sq[i] += noise * noise;
    }
  }
  EXPECT_LE(max_abs, 0.01 + 1e-7);  // float rounding of the obs quaternion
  EXPECT_GT(max_abs, 0.0099);
  const double variance = 0.02 * 0.02 / 12.0;
  for (int i = 0; i < 47; ++i) {
    const double mean = sum[i] / kResets;
    EXPECT_NEAR(mean, 0.0, 5 * std::sqrt(variance / kResets)) << i;
    EXPECT_NEAR(sum_sq[i] / kResets - mean * mean, variance, 0.1 * variance) << i;
  }
}

}  // namespace
}  // namespace pbac::vecenv
