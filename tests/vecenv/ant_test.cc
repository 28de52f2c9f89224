// Ant-v5 and its sparse / very-sparse variants against ../shared/spec/environments.md §5, §7,
// §13.2.1, §14.
#include <algorithm>
#include <cmath>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "core/rng.h"
#include "test_util.h"

namespace pbac::vecenv {
namespace {

using testing::DataOf;
using testing::MakeMujocoTask;

constexpr int kObs = 105;
constexpr int kAct = 8;

TEST(Ant, SpecAndModelDims) {
  auto task = MakeMujocoTask("ant");
  const TaskSpec& s = task->spec();
  testing::ExpectTaskFacts(*task, {.obs_dim = kObs, .act_dim = kAct, .action_scale = 1.0,
                                   .frame_skip = 5, .timestep = 0.01, .max_episode_steps = 1000,
                                   .post_step = PostStep::kRnePostConstraint, .nq = 15, .nv = 14,
                                   .nu = 8, .nbody = 14, .integrator = mjINT_RK4});
  EXPECT_EQ(s.reward_variant, "dense healthy=1 forward=1 w=0.5 contact=0.0005");
  const mjModel& m = task->model();
  const double qpos0[15] = {0, 0, 0.75, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  for (int i = 0; i < 15; ++i) EXPECT_DOUBLE_EQ(m.qpos0[i], qpos0[i]) << i;
  // Actuator order hip_4, ankle_4, hip_1, ankle_1, ..., hip_3, ankle_3 (differs from joint order).
  const char* actuated[8] = {"hip_4", "ankle_4", "hip_1", "ankle_1",
                             "hip_2", "ankle_2", "hip_3", "ankle_3"};
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(m.actuator_trnid[2 * i], mj_name2id(&m, mjOBJ_JOINT, actuated[i])) << i;
    EXPECT_EQ(m.actuator_gear[6 * i], 150);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i], -1);
    EXPECT_EQ(m.actuator_ctrlrange[2 * i + 1], 1);
  }
  EXPECT_EQ(MakeMujocoTask("ant-sparse")->spec().reward_variant, "position-delay c=0 w=0.5");
  EXPECT_EQ(MakeMujocoTask("ant-verysparse")->spec().reward_variant, "position-delay c=2 w=0.5");
}

TEST(Ant, BodyMasses) {  // §14.1
  auto task = MakeMujocoTask("ant");
  const mjModel& m = task->model();
  const char* legs[4] = {"front_left_leg", "front_right_leg", "back_leg", "right_back_leg"};
  const char* aux[4] = {"aux_1", "aux_2", "aux_3", "aux_4"};
  EXPECT_EQ(testing::BodyId(m, "torso"), 1);
  EXPECT_NEAR(m.body_mass[1], 0.327249, 1e-6);
  double total = 0;
  for (int i = 1; i < m.nbody; ++i) total += m.body_mass[i];
  EXPECT_NEAR(total, 0.910880, 1e-6);
  for (int k = 0; k < 4; ++k) {
    const int a = testing::BodyId(m, legs[k]), b = testing::BodyId(m, aux[k]);
    EXPECT_EQ(a, 2 + 3 * k) << legs[k];  // body order fixes obs layout and contact ordering
    EXPECT_EQ(b, 3 + 3 * k) << aux[k];
    EXPECT_NEAR(m.body_mass[a], 0.039158, 1e-6);
    EXPECT_NEAR(m.body_mass[b], 0.039158, 1e-6);
    EXPECT_NEAR(m.body_mass[4 + 3 * k], 0.067592, 1e-6);
    EXPECT_EQ(m.body_parentid[4 + 3 * k], b);
  }
}

TEST(Ant, RolloutFingerprintMatchesOriginalModel) {  // §14.2
  auto task = MakeMujocoTask("ant");
  const auto f = testing::RunFingerprint(*task, -1, 0.0, /*rne_post=*/true);
  EXPECT_NEAR(f.qpos[0], -0.131761, 1e-6);
  EXPECT_NEAR(f.qpos[1], 0.084571, 1e-6);
  EXPECT_NEAR(f.qpos[2], 0.749036, 1e-6);
  EXPECT_NEAR(f.sum_abs_qpos, 7.683282, 1e-6);
  EXPECT_NEAR(f.sum_abs_qvel, 8.799668, 1e-6);
  EXPECT_EQ(f.sum_cfrc_ext_sq, 0.0);  // airborne at that instant
}

double Clip1(double x) { return std::clamp(x, -1.0, 1.0); }

// The Gymnasium-v5 reward, observation and termination, recomputed from the state reached.
testing::ExpectedStep AntFromState(const mjData* d, double x_before, const float* a, bool delay,
                                   double c, double w) {
  testing::ExpectedStep e;
  const double* q = d->qpos;
  const double* v = d->qvel;
  for (int i = 2; i < 15; ++i) e.obs.push_back(static_cast<float>(q[i]));
  for (int i = 0; i < 14; ++i) e.obs.push_back(static_cast<float>(v[i]));
  for (int b = 1; b < 14; ++b) {
    for (int j = 0; j < 6; ++j) e.obs.push_back(static_cast<float>(Clip1(d->cfrc_ext[6 * b + j])));
  }
  bool finite = true;
  for (int i = 0; i < 15; ++i) finite = finite && std::isfinite(q[i]);
  for (int i = 0; i < 14; ++i) finite = finite && std::isfinite(v[i]);
  const bool healthy = finite && q[2] >= 0.2 && q[2] <= 1.0;
  double sum_sq = 0, contact = 0;
  for (int i = 0; i < kAct; ++i) sum_sq += double{a[i]} * a[i];
  for (int i = 0; i < 6 * 14; ++i) contact += Clip1(d->cfrc_ext[i]) * Clip1(d->cfrc_ext[i]);
  const double x_after = d->xpos[3 * 1];  // torso frame origin, as mj_step left it
  e.reward = delay ? (q[0] >= c ? v[0] : 0.0) - w * sum_sq
                   : (healthy ? 1.0 : 0.0) + (x_after - x_before) / 0.05 - w * sum_sq -
                         5e-4 * contact;
  e.terminated = !healthy;
  return e;
}

void CheckRolloutAgainstState(const char* id, bool delay, double c, double w, int steps) {
  int contact_steps = 0, clipped = 0, stage_offsets = 0, gated = 0;
  testing::CheckStepsAgainstState(
      *MakeMujocoTask(id), steps,
      [](const mjData* d) { return d->xpos[3]; },  // the torso's frame origin
      [&](const mjData* d, double x_before, const float* a) {
        return AntFromState(d, x_before, a, delay, c, w);
      },
      [&](const mjData* d, int) {
        for (int j = 0; j < 6; ++j) EXPECT_EQ(d->cfrc_ext[j], 0.0) << "world row";
        double contact = 0;
        for (int i = 6; i < 6 * 14; ++i) {
          contact += d->cfrc_ext[i] * d->cfrc_ext[i];
          clipped += std::abs(d->cfrc_ext[i]) > 1.0;
        }
        contact_steps += contact > 0;
        stage_offsets += d->xpos[3] != d->qpos[0];  // RK4 last-stage kinematics, no extra forward
        gated += d->qpos[0] >= c;
      },
      /*reset_every=*/250);
  EXPECT_GT(contact_steps, steps / 10) << "the rollout should cover contact forces";
  EXPECT_GT(clipped, 0) << "the rollout should cover clipped contact forces";
  EXPECT_GT(stage_offsets, 0) << "xpos should be the RK4 stage kinematics, not the final state";
  if (delay && c == 0.0) {
    EXPECT_GT(gated, 0);
    EXPECT_LT(gated, steps);
  }
}

TEST(Ant, DenseRewardObservationTerminationFromState) {
  CheckRolloutAgainstState("ant", false, 0, 0.5, 1000);
}
TEST(Ant, SparseIsPositionDelayAtZeroWithoutContactCost) {
  CheckRolloutAgainstState("ant-sparse", true, 0.0, 0.5, 1000);
}
TEST(Ant, VerySparseIsPositionDelayAtTwo) {
  CheckRolloutAgainstState("ant-verysparse", true, 2.0, 0.5, 500);
}

// The standing state qpos0 with one coordinate perturbed; returns `terminated`.
bool TerminatedAt(const MujocoTask& task, int qpos_index, double qpos_value, int qvel_index = -1,
                  double qvel_value = 0) {
  DataPtr d = MakeData(task.model());
  mj_resetData(&task.model(), d.get());
  if (qpos_index >= 0) d->qpos[qpos_index] = qpos_value;
  if (qvel_index >= 0) d->qvel[qvel_index] = qvel_value;
  float obs[kObs];
  const float a[kAct] = {};
  return task.AfterStep(d.get(), PreStep{0.0}, a, obs).terminated;
}

TEST(Ant, TerminationBoundsAreInclusiveAndStateMustBeFinite) {  // §5.5
  auto task = MakeMujocoTask("ant");
  EXPECT_FALSE(TerminatedAt(*task, -1, 0));
  EXPECT_FALSE(TerminatedAt(*task, 2, 0.2));  // z ∈ [0.2, 1.0] inclusive
  EXPECT_TRUE(TerminatedAt(*task, 2, std::nextafter(0.2, 0.0)));
  EXPECT_FALSE(TerminatedAt(*task, 2, 1.0));
  EXPECT_TRUE(TerminatedAt(*task, 2, std::nextafter(1.0, 2.0)));
  EXPECT_TRUE(TerminatedAt(*task, 2, std::nan("")));
  EXPECT_TRUE(TerminatedAt(*task, 0, std::nan("")));  // x is not observed but must be finite
  EXPECT_TRUE(TerminatedAt(*task, 9, INFINITY));
  EXPECT_TRUE(TerminatedAt(*task, -1, 0, 0, std::nan("")));
  EXPECT_TRUE(TerminatedAt(*task, -1, 0, 13, -INFINITY));
  // No state-range test: large finite values never terminate.
  EXPECT_FALSE(TerminatedAt(*task, 0, 500.0));
  EXPECT_FALSE(TerminatedAt(*task, 8, 1000.0));
  EXPECT_FALSE(TerminatedAt(*task, -1, 0, 5, 1e6));
}

TEST(Ant, ContactForcesAreClippedPerElementInObservationAndCost) {
  for (const char* id : {"ant", "ant-sparse"}) {
    auto task = MakeMujocoTask(id);
    DataPtr d = MakeData(task->model());
    mj_resetData(&task->model(), d.get());
    d->cfrc_ext[6 * 2 + 0] = 5.0;     // body 2 torque x -> 1
    d->cfrc_ext[6 * 3 + 4] = -0.5;    // body 3 force y -> -0.5
    d->cfrc_ext[6 * 13 + 5] = -40.0;  // body 13 force z -> -1
    d->qvel[7] = 12.5;                // velocities are not clipped
    float obs[kObs];
    const float a[kAct] = {1.0f, 0, 0, 0, 0, 0, 0, -1.0f};
    const double r = task->AfterStep(d.get(), PreStep{0.0}, a, obs).reward;
    EXPECT_EQ(obs[13 + 7], 12.5f);
    EXPECT_EQ(obs[27 + 6 * 1 + 0], 1.0f);
    EXPECT_EQ(obs[27 + 6 * 2 + 4], -0.5f);
    EXPECT_EQ(obs[27 + 6 * 12 + 5], -1.0f);
    EXPECT_EQ(obs[27 + 6 * 12 + 4], 0.0f);
    if (std::string_view(id) == "ant") {
      // healthy at qpos0, no motion: 1 + 0 − 0.5·2 − 5e-4·(1 + 0.25 + 1)
      EXPECT_NEAR(r, 1.0 - 1.0 - 5e-4 * 2.25, 1e-12);
    } else {
      EXPECT_NEAR(r, 0.0 - 0.5 * 2, 1e-12);  // qvel[0] = 0 at x = 0 ≥ c; no contact cost
    }
  }
}

TEST(Ant, OptionsOverrideDelayAndControlWeight) {
  auto task = MakeMujocoTask("ant", {.delay = 0.5, .ctrl_cost_weight = 0.1});
  EXPECT_EQ(task->spec().reward_variant, "position-delay c=0.5 w=0.1");
  auto dense = MakeMujocoTask("ant", {.ctrl_cost_weight = 0.25});
  EXPECT_EQ(dense->spec().reward_variant, "dense healthy=1 forward=1 w=0.25 contact=0.0005");
}

TEST(Ant, ResetObservationKeepsTheSampledQuaternion) {  // §13.2.1 faithful option
  auto task = MakeMujocoTask("ant");
  const mjModel& m = task->model();
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  core::RngStream rng(11, core::StreamPurpose::kTest, 0);
  core::RngStream replay(11, core::StreamPurpose::kTest, 0);
  float obs[kObs];
  for (int r = 0; r < 20; ++r) {
    env->Reset(rng, obs);
    double sampled[15];
    for (int i = 0; i < 15; ++i) sampled[i] = m.qpos0[i] + replay.Uniform(-0.1, 0.1);
    for (int i = 0; i < 14; ++i) replay.Normal();
    double norm_obs = 0, norm_data = 0;
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(obs[1 + i], static_cast<float>(sampled[3 + i])) << "reset " << r;
      norm_obs += double{obs[1 + i]} * obs[1 + i];
      norm_data += d->qpos[3 + i] * d->qpos[3 + i];
    }
    EXPECT_GT(std::abs(norm_obs - 1.0), 1e-4);  // un-normalised, as on MuJoCo >= 3.2
    EXPECT_NEAR(norm_data, 1.0, 1e-12);         // 2.2.2 normalises qpos in place; physics same
    for (int i = 0; i < 15; ++i) {
      if (i < 3 || i >= 7) {
        EXPECT_EQ(d->qpos[i], sampled[i]);
      }
    }
    EXPECT_EQ(obs[0], static_cast<float>(d->qpos[2]));
    for (int i = 5; i < 13; ++i) EXPECT_EQ(obs[i], static_cast<float>(d->qpos[i + 2]));
    for (int i = 0; i < 14; ++i) EXPECT_EQ(obs[13 + i], static_cast<float>(d->qvel[i]));
    for (int i = 27; i < kObs; ++i) EXPECT_EQ(obs[i], 0.0f) << "no rnePost on reset";
  }
}

TEST(Ant, ResetNoiseBounds) {  // §5.6: qpos U(±0.1) on all 15, qvel 0.1·N(0, 1) on all 14
  constexpr int kResets = 4000;
  const auto task = MakeMujocoTask("ant");
  const mjModel& m = task->model();
  const testing::ResetNoise r = testing::MeasureResetNoise(
      *task, kResets, [&](const mjData*, const float* obs, double* noise) {
        // The sampled quaternion, from the observation (MuJoCo normalises qpos in place).
        for (int i = 3; i < 7; ++i) noise[i] = double{obs[i - 2]} - m.qpos0[i];
      });
  EXPECT_LE(r.max_abs_qpos, 0.1 + 1e-7);  // float rounding of the obs quaternion
  EXPECT_GT(r.max_abs_qpos, 0.099);
  testing::ExpectNoiseMoments(r, 0, 15, 0.2 * 0.2 / 12.0, kResets);
  testing::ExpectNoiseMoments(r, 15, 29, 0.01, kResets);
}

}  // namespace
}  // namespace pbac::vecenv
