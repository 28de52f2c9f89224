// Meta-World v2 reach, sparse goal-hidden (metaworld-reach), against ../shared/spec/metaworld.md
// §2-§6: the model, the mocap control, the reset (settling steps, layout once per seed), the
// observation read back from the state, success and reward, a scripted reach and VecEnv's
// success output (determinism and checkpoints: every task's, tests/vecenv/vec_env_test.cc).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "metaworld_test_util.h"

namespace pbac::vecenv {
namespace {

using testing::BodyId;
using testing::DataOf;
using testing::MakeMujocoTask;
namespace mw = testing::metaworld;
using mw::ResetStream;

constexpr char kId[] = "metaworld-reach";
constexpr std::array<double, 3> kHandInit = {0.0, 0.6, 0.2};
using mw::kMocapHigh;
using mw::kMocapLow;

struct Ids {
  mw::ArmIds arm;
  int obj, obj_geom;
};

Ids IdsOf(const mjModel& m) {
  return {mw::ArmIdsOf(m), BodyId(m, "obj"), mj_name2id(&m, mjOBJ_GEOM, "objGeom")};
}

std::array<double, 3> Tcp(const Ids& ids, const mjData* d) { return mw::Tcp(ids.arm, d); }

std::array<double, 3> Goal(const mjData* d) { return {d->userdata[0], d->userdata[1], d->userdata[2]}; }

double Distance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

TEST(MetaWorldReach, SpecAndModel) {
  auto task = MakeMujocoTask(kId);
  mw::ExpectSawyerSpecAndModel(*task);
  const mjModel& m = task->model();
  EXPECT_EQ(m.nq, 16);
  EXPECT_EQ(m.nv, 15);
  EXPECT_EQ(m.nmocap, 1);
  // Joints: 7 arm hinges, the two gripper slides, the object's free joint (qpos[9:16]).
  const std::array<std::pair<const char*, std::array<double, 2>>, 9> ranges = {{
      {"right_j0", {-3.0503, 3.0503}}, {"right_j1", {-3.8, -0.5}},
      {"right_j2", {-3.0426, 3.0426}}, {"right_j3", {-3.0439, 3.0439}},
      {"right_j4", {-2.9761, 2.9761}}, {"right_j5", {-2.9761, 2.9761}},
      {"right_j6", {-4.7124, 4.7124}}, {"r_close", {0.0, 0.04}}, {"l_close", {-0.03, 0.0}}}};
  for (int j = 0; j < 9; ++j) {
    const int id = mj_name2id(&m, mjOBJ_JOINT, ranges[j].first);
    ASSERT_GE(id, 0) << ranges[j].first;
    EXPECT_EQ(m.jnt_qposadr[id], j) << ranges[j].first;
    EXPECT_EQ(m.jnt_limited[id], 1);
    EXPECT_DOUBLE_EQ(m.jnt_range[2 * id], ranges[j].second[0]) << ranges[j].first;
    EXPECT_DOUBLE_EQ(m.jnt_range[2 * id + 1], ranges[j].second[1]) << ranges[j].first;
    EXPECT_DOUBLE_EQ(m.dof_damping[j], j < 7 ? 10.0 : 1000.0) << ranges[j].first;
    EXPECT_DOUBLE_EQ(m.dof_armature[j], j < 7 ? 0.001 : 100.0) << ranges[j].first;
  }
  const int obj_joint = mj_name2id(&m, mjOBJ_JOINT, "objjoint");
  EXPECT_EQ(m.jnt_type[obj_joint], mjJNT_FREE);
  EXPECT_EQ(m.jnt_qposadr[obj_joint], 9);
  for (int i = 9; i < 15; ++i) {
    EXPECT_EQ(m.dof_damping[i], 0.0);
    EXPECT_EQ(m.dof_armature[i], 0.0);
  }
  // The gripper servos: position actuators, kp 400, ctrlrange [-1, 1].
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(m.actuator_trnid[2 * i], i == 0 ? mj_name2id(&m, mjOBJ_JOINT, "r_close")
                                              : mj_name2id(&m, mjOBJ_JOINT, "l_close"));
    EXPECT_DOUBLE_EQ(m.actuator_gainprm[mjNGAIN * i], 400.0);
    EXPECT_DOUBLE_EQ(m.actuator_biasprm[mjNBIAS * i + 1], -400.0);
    EXPECT_EQ(m.actuator_ctrllimited[i], 1);
    EXPECT_DOUBLE_EQ(m.actuator_ctrlrange[2 * i], -1.0);
    EXPECT_DOUBLE_EQ(m.actuator_ctrlrange[2 * i + 1], 1.0);
  }
}

// The original's <inertial> values, and the masses its inertia rule gives (claws from their
// group-4 boxes at density 1000; hand and pads none).
TEST(MetaWorldReach, BodyMasses) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  const std::array<std::pair<const char*, double>, 19> masses = {{
      {"right_l0", 5.3213}, {"head", 1.5795}, {"screen", 0.0001}, {"right_torso_itb", 0.0001},
      {"right_l1", 4.505}, {"right_l2", 1.745}, {"right_l3", 2.5097}, {"right_l4", 1.1136},
      {"right_arm_itb", 0.0001}, {"right_l5", 1.5625}, {"right_l6", 0.3292},
      {"right_hand", 1e-8}, {"hand", 0.0}, {"rightclaw", 0.0162}, {"rightpad", 0.0},
      {"leftclaw", 0.0162}, {"leftpad", 0.0}, {"obj", 0.75}, {"right_l4_2", 1e-8}}};
  for (const auto& [name, mass] : masses) EXPECT_NEAR(m.body_mass[BodyId(m, name)], mass, 1e-12) << name;
  const int l0 = BodyId(m, "right_l0");
  EXPECT_NEAR(m.body_inertia[3 * l0], 0.0651588, 1e-12);
  EXPECT_NEAR(m.body_inertia[3 * l0 + 1], 0.0510944, 1e-12);
  EXPECT_NEAR(m.body_inertia[3 * l0 + 2], 0.0186218, 1e-12);
  const int claw = BodyId(m, "rightclaw");  // box 0.09 x 0.006 x 0.03 m
  EXPECT_NEAR(m.body_inertia[3 * claw], 0.0162 / 12 * (0.006 * 0.006 + 0.03 * 0.03), 1e-12);
  EXPECT_NEAR(m.body_inertia[3 * claw + 1], 0.0162 / 12 * (0.09 * 0.09 + 0.03 * 0.03), 1e-12);
  EXPECT_NEAR(m.body_inertia[3 * claw + 2], 0.0162 / 12 * (0.09 * 0.09 + 0.006 * 0.006), 1e-12);
}

// Reference values from Meta-World's own model (sawyer_reach_v2.xml at fb7ee00e with its meshes
// and includes, loaded by MuJoCo 2.2.2 with the weld rewrite) run through the same procedure:
// the reset (object at (0.05, 0.65, 0.02)), then 200 steps of a(t) = (0.8 sin 0.05t,
// 0.8 sin(0.037t + 1), 0.3 sin 0.03t, sin 0.1t), which keep the gripper clear of the object
// (the only contact is the object resting on the table; the layout does not matter). Ours
// reproduced them to all 9 digits.
TEST(MetaWorldReach, RolloutFingerprintMatchesMetaWorldsModel) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  const Ids ids = IdsOf(m);
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  core::RngStream rng = ResetStream(9);
  env->Reset(rng, obs.data());
  const double settled[9] = {1.882615787, -0.593460004, -0.959474307, 1.648328539, 0.923299052,
                             1.026889631, 2.323405706, -0.000171909, 0.000171745};
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(d->qpos[i], settled[i], 1e-8) << i;
  EXPECT_NEAR(d->xpos[3 * ids.arm.hand], 0.006152352, 1e-8);
  EXPECT_NEAR(d->xpos[3 * ids.arm.hand + 1], 0.600189803, 1e-8);
  EXPECT_NEAR(d->xpos[3 * ids.arm.hand + 2], 0.194301175, 1e-8);
  for (int t = 0; t < 200; ++t) {
    const float a[4] = {static_cast<float>(0.8 * std::sin(0.05 * t)),
                        static_cast<float>(0.8 * std::sin(0.037 * t + 1)),
                        static_cast<float>(0.3 * std::sin(0.03 * t)),
                        static_cast<float>(std::sin(0.1 * t))};
    ASSERT_FALSE(env->Step(a, obs.data()).physics_fault);
    ASSERT_EQ(d->ncon, 1) << t;
  }
  const std::array<double, 3> tcp = Tcp(ids, d);
  EXPECT_NEAR(d->xpos[3 * ids.arm.hand], 0.299005155, 1e-6);
  EXPECT_NEAR(d->xpos[3 * ids.arm.hand + 1], 0.787749620, 1e-6);
  EXPECT_NEAR(d->xpos[3 * ids.arm.hand + 2], 0.197322253, 1e-6);
  EXPECT_NEAR(tcp[0], 0.299101359, 1e-6);
  EXPECT_NEAR(tcp[1], 0.789261622, 1e-6);
  EXPECT_NEAR(tcp[2], 0.152347761, 1e-6);
  EXPECT_NEAR(obs[3], 0.805821444, 1e-6);
  double sum_abs_qpos = 0, sum_abs_qvel = 0;
  for (int i = 0; i < 9; ++i) sum_abs_qpos += std::abs(d->qpos[i]);
  for (int i = 0; i < 9; ++i) sum_abs_qvel += std::abs(d->qvel[i]);
  EXPECT_NEAR(sum_abs_qpos, 6.516786965, 1e-6);
  EXPECT_NEAR(sum_abs_qvel, 6.981835688, 1e-6);
  EXPECT_NEAR(d->qpos[7], 0.009728272, 1e-8);
  EXPECT_NEAR(d->qpos[8], -0.009689583, 1e-8);
}

// The env's reset equals the procedure run by hand: mj_resetData, 50 x (mocap to the start pose,
// grippers open, 5 substeps, mj_rnePostConstraint), the object to its layout position at rest,
// mj_forward. Bit for bit, so restoring the settled state is the same as settling every time.
TEST(MetaWorldReach, ResetEqualsTheSettlingProcedure) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  auto env = task->MakeInstance();
  std::vector<float> obs(39);
  core::RngStream rng = ResetStream(7);
  env->Reset(rng, obs.data());
  const mjData* a = DataOf(*env);

  DataPtr b = MakeData(m);
  mj_resetData(&m, b.get());
  mw::SettleByHand(m, b.get(), mw::ArmIdsOf(m), kHandInit);
  for (int k = 0; k < 3; ++k) b->qpos[9 + k] = a->userdata[3 + k];
  for (int k = 0; k < 6; ++k) b->qvel[9 + k] = 0;
  mj_forward(&m, b.get());
  const auto same = [](const mjtNum* x, const mjtNum* y, int n) {
    return std::memcmp(x, y, sizeof(mjtNum) * n) == 0;
  };
  EXPECT_EQ(a->time, b->time);
  EXPECT_TRUE(same(a->qpos, b->qpos, m.nq));
  EXPECT_TRUE(same(a->qvel, b->qvel, m.nv));
  EXPECT_TRUE(same(a->ctrl, b->ctrl, m.nu));
  EXPECT_TRUE(same(a->qacc_warmstart, b->qacc_warmstart, m.nv));
  EXPECT_TRUE(same(a->mocap_pos, b->mocap_pos, 3));
  EXPECT_TRUE(same(a->mocap_quat, b->mocap_quat, 4));
  EXPECT_TRUE(same(a->xpos, b->xpos, 3 * m.nbody));
  EXPECT_TRUE(same(a->site_xpos, b->site_xpos, 3 * m.nsite));
  EXPECT_TRUE(same(a->geom_xmat, b->geom_xmat, 9 * m.ngeom));
  EXPECT_TRUE(same(a->qacc, b->qacc, m.nv));
  EXPECT_EQ(a->ncon, b->ncon);
  // MuJoCo 2.2.2 normalises the mocap quaternion (1, 0, 1, 0) in place.
  EXPECT_NEAR(a->mocap_quat[0], std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(a->mocap_quat[2], std::sqrt(0.5), 1e-15);
}

// §4: the hand is at its start pose, the grippers open, the layout is drawn once per seed (the
// same for every env index, stream purpose, epoch and episode), inside its ranges, with the
// object at least 0.15 from the goal in xy.
TEST(MetaWorldReach, ResetStartPoseAndLayoutOncePerSeed) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  const Ids ids = IdsOf(m);
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  std::vector<std::array<double, 6>> layouts;
  for (uint64_t seed = 1; seed <= 200; ++seed) {
    core::RngStream rng = ResetStream(seed);
    env->Reset(rng, obs.data());
    std::array<double, 6> layout;
    for (int k = 0; k < 3; ++k) {
      layout[k] = d->userdata[3 + k];
      layout[3 + k] = d->userdata[k];
      ASSERT_EQ(d->qpos[9 + k], layout[k]);
      ASSERT_EQ(d->mocap_pos[3 * ids.arm.mocap + k], kHandInit[k]);
      // The weld holds the hand within a centimetre of the mocap after the settling steps.
      ASSERT_NEAR(d->xpos[3 * ids.arm.hand + k], kHandInit[k], 0.01) << k;
    }
    for (int k = 0; k < 6; ++k) ASSERT_EQ(d->qvel[9 + k], 0.0);
    ASSERT_EQ(d->ctrl[0], -1.0);
    ASSERT_EQ(d->ctrl[1], 1.0);
    ASSERT_GE(d->qpos[1], -3.8);  // right_j1 settled into its range
    ASSERT_LE(d->qpos[1], -0.5);
    ASSERT_GT(obs[3], 0.95f);  // fingers open
    const std::array<double, 6> lo = {-0.1, 0.6, 0.02, -0.1, 0.8, 0.05};
    const std::array<double, 6> hi = {0.1, 0.7, 0.02, 0.1, 0.9, 0.3};
    for (int k = 0; k < 6; ++k) {
      ASSERT_GE(layout[k], lo[k]);
      ASSERT_LE(layout[k], hi[k]);
    }
    ASSERT_GE(std::hypot(layout[0] - layout[3], layout[1] - layout[4]), 0.15);
    // Another env index, the evaluation stream, another epoch, a used stream: the same layout.
    for (core::RngStream other :
         {ResetStream(seed, 5), core::RngStream(seed, core::StreamPurpose::kEvalEnvReset, 3),
          ResetStream(seed, (uint64_t{4} << 32) | 2), rng}) {
      std::vector<float> again(39);
      env->Reset(other, again.data());
      ASSERT_EQ(std::memcmp(obs.data(), again.data(), sizeof(float) * 39), 0) << seed;
    }
    layouts.push_back(layout);
  }
  // Different seeds give different layouts that cover the ranges.
  std::array<double, 6> lo_seen, hi_seen;
  lo_seen.fill(1e9);
  hi_seen.fill(-1e9);
  for (size_t i = 0; i < layouts.size(); ++i) {
    if (i > 0) {
      EXPECT_NE(layouts[i], layouts[i - 1]);
    }
    for (int k = 0; k < 6; ++k) {
      lo_seen[k] = std::min(lo_seen[k], layouts[i][k]);
      hi_seen[k] = std::max(hi_seen[k], layouts[i][k]);
    }
  }
  EXPECT_LT(lo_seen[0], -0.09);
  EXPECT_GT(hi_seen[0], 0.09);
  EXPECT_LT(lo_seen[5], 0.07);
  EXPECT_GT(hi_seen[5], 0.28);
}

// The quaternion slot follows scipy's Rotation.from_matrix(xmat).as_quat(): (x, y, z, w), the
// sign chosen by scipy's branch. Expected values computed with scipy 1.10.1.
TEST(MetaWorldReach, ObjectQuaternionIsScipysFromMatrix) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  core::RngStream rng = ResetStream(1);
  env->Reset(rng, obs.data());
  EXPECT_NEAR(obs[7], 0.0f, 1e-4);  // upright: (0, 0, 0, 1)
  EXPECT_NEAR(obs[8], 0.0f, 1e-4);
  EXPECT_NEAR(obs[9], 0.0f, 1e-4);
  EXPECT_NEAR(obs[10], 1.0f, 1e-6);
  struct Case {
    std::array<double, 4> mujoco_wxyz, scipy_xyzw;
  };
  const Case cases[] = {
      {{-0.102597835209, 0.307793505626, 0.923380516877, 0.205195670417},
       {0.307793505626, 0.923380516877, 0.205195670417, -0.102597835209}},
      {{0.205195670417, -0.923380516877, 0.102597835209, -0.307793505626},
       {0.923380516877, -0.102597835209, 0.307793505626, -0.205195670417}},
      {{-0.923380516877, 0.102597835209, -0.205195670417, 0.307793505626},
       {-0.102597835209, 0.205195670417, -0.307793505626, 0.923380516877}},
  };
  const float action[4] = {0, 0, 0, 0};
  for (const Case& c : cases) {
    std::copy(c.mujoco_wxyz.begin(), c.mujoco_wxyz.end(), d->qpos + 12);
    mj_forward(&m, d);
    task->AfterStep(d, PreStep{}, action, obs.data());
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(obs[7 + k], c.scipy_xyzw[k], 1e-6) << k;
  }
}

// One frame of the observation recomputed from the state (§3), in double, clipped, as floats.
std::array<float, 18> FrameFromState(const Ids& ids, const mjData* d) {
  std::array<float, 18> f{};
  const std::array<float, 4> arm = mw::ArmFrameFromState(ids.arm, d);
  std::copy(arm.begin(), arm.end(), f.begin());
  for (int k = 0; k < 3; ++k) f[4 + k] = static_cast<float>(d->xpos[3 * ids.obj + k]);
  // The object's geom sits at its body origin unrotated: its quaternion is the body's, up to sign.
  const double* q = d->xquat + 4 * ids.obj;
  const double xyzw[4] = {q[1], q[2], q[3], q[0]};
  int largest = 0;
  for (int k = 1; k < 4; ++k) {
    if (std::abs(xyzw[k]) > std::abs(xyzw[largest])) largest = k;
  }
  for (int k = 0; k < 4; ++k) f[7 + k] = static_cast<float>(xyzw[largest] < 0 ? -xyzw[k] : xyzw[k]);
  return f;
}

// Every observation of a random rollout against the state (§3): hand position (the hand body,
// 4.5 cm above the fingertip midpoint tcp, not the tcp), gripper opening, object position and
// quaternion, the zero padding, the previous frame (the previous observation's first half, byte
// for byte; at a reset the same frame twice) and the hidden goal. Also the mocap update and the
// gripper controls (§2), and reward from the state.
TEST(MetaWorldReach, ObservationControlAndRewardFromState) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  const Ids ids = IdsOf(m);
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  core::RngStream rng = ResetStream(3);
  core::RngStream action_rng(3, core::StreamPurpose::kTest, 1);
  std::vector<float> obs(39), prev(39);
  env->Reset(rng, obs.data());
  EXPECT_EQ(std::memcmp(obs.data(), obs.data() + 18, sizeof(float) * 18), 0);
  double min_hand_tcp_dz = 1, max_hand_tcp_dz = 0;
  for (int t = 0; t < 300; ++t) {
    prev = obs;
    std::array<double, 3> mocap_before;
    std::copy_n(d->mocap_pos + 3 * ids.arm.mocap, 3, mocap_before.begin());
    float a[4];
    for (float& x : a) x = static_cast<float>(action_rng.Uniform(-1, 1));
    if (t < 60) a[1] = 1.0f, a[2] = -1.0f;  // toward the back wall and the table: contacts
    const StepOutcome out = env->Step(a, obs.data());
    ASSERT_FALSE(out.physics_fault) << t;
    EXPECT_FALSE(out.terminated);
    // Mocap: + 0.01 a (float32), clipped to the box; orientation (1, 0, 1, 0) normalised.
    mw::ExpectArmControl(ids.arm, d, mocap_before, a, t);
    EXPECT_NEAR(d->mocap_quat[4 * ids.arm.mocap], std::sqrt(0.5), 1e-15);
    EXPECT_NEAR(d->mocap_quat[4 * ids.arm.mocap + 2], std::sqrt(0.5), 1e-15);
    // Observation.
    const std::array<float, 18> f = FrameFromState(ids, d);
    for (int k = 0; k < 7; ++k) EXPECT_EQ(obs[k], f[k]) << t << " " << k;
    for (int k = 7; k < 11; ++k) EXPECT_NEAR(obs[k], f[k], 1e-6) << t << " " << k;
    for (int k = 11; k < 18; ++k) EXPECT_EQ(obs[k], 0.0f);
    EXPECT_EQ(std::memcmp(obs.data() + 18, prev.data(), sizeof(float) * 18), 0) << t;
    for (int k = 36; k < 39; ++k) EXPECT_EQ(obs[k], 0.0f);
    // The final state's kinematics: the PostStep mj_forward ran.
    DataPtr check = MakeData(m);
    mj_copyData(check.get(), &m, d);
    mj_kinematics(&m, check.get());
    EXPECT_EQ(std::memcmp(check->xpos, d->xpos, sizeof(mjtNum) * 3 * m.nbody), 0) << t;
    // Reward from the state.
    const double dist = Distance(Tcp(ids, d), Goal(d));
    EXPECT_EQ(out.reward, dist <= 0.05 ? 0.0 : -1.0) << t;
    const double dz = d->xpos[3 * ids.arm.hand + 2] - Tcp(ids, d)[2];
    min_hand_tcp_dz = std::min(min_hand_tcp_dz, dz);
    max_hand_tcp_dz = std::max(max_hand_tcp_dz, dz);
  }
  EXPECT_NEAR(min_hand_tcp_dz, 0.045, 0.005);
  EXPECT_NEAR(max_hand_tcp_dz, 0.045, 0.005);
}

// Success is |tcp - goal| <= 0.05 (inclusive), reward success - 1.
TEST(MetaWorldReach, SuccessThreshold) {
  auto task = MakeMujocoTask(kId);
  const Ids ids = IdsOf(task->model());
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  core::RngStream rng = ResetStream(2);
  env->Reset(rng, obs.data());
  const std::array<double, 3> tcp = Tcp(ids, d);
  const double dir[3] = {0.6, -0.48, 0.64};  // a unit vector
  const float action[4] = {0, 0, 0, 0};
  auto reward_at = [&](double distance) {
    for (int k = 0; k < 3; ++k) d->userdata[k] = tcp[k] + distance * dir[k];
    return task->AfterStep(d, PreStep{}, action, obs.data()).reward;
  };
  EXPECT_EQ(reward_at(0.0), 0.0);
  EXPECT_EQ(reward_at(0.0499), 0.0);
  EXPECT_EQ(reward_at(0.0501), -1.0);
  EXPECT_EQ(reward_at(0.3), -1.0);
  for (int k = 36; k < 39; ++k) EXPECT_EQ(obs[k], 0.0f);  // the goal stays hidden
}

// Holding the action at the box's corners: the mocap stops exactly at the clipping box (§2) and
// the hand's observation stays inside its bounds. The arm cannot follow the mocap everywhere in
// the box (at (0, 1.0, 0.05) the hand stops near y = 0.89: the same in Meta-World's own model).
TEST(MetaWorldReach, MocapStopsAtTheClippingBox) {
  auto task = MakeMujocoTask(kId);
  const Ids ids = IdsOf(task->model());
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  for (const std::array<float, 4>& push :
       {std::array<float, 4>{1, 1, -1, 1}, std::array<float, 4>{-1, 1, -1, -1},
        std::array<float, 4>{0, 1, -1, 1}, std::array<float, 4>{-1, -1, 1, 0},
        std::array<float, 4>{1, -1, 1, 1}}) {
    core::RngStream rng = ResetStream(4);
    env->Reset(rng, obs.data());
    for (int t = 0; t < 150; ++t) {
      ASSERT_FALSE(env->Step(push.data(), obs.data()).physics_fault) << t;
      EXPECT_GE(obs[0], -0.525f);
      EXPECT_LE(obs[0], 0.525f);
      EXPECT_GE(obs[1], 0.348f);
      EXPECT_LE(obs[1], 1.025f);
      EXPECT_GE(obs[2], -0.0525f);
      EXPECT_LE(obs[2], 0.7f);
    }
    for (int k = 0; k < 3; ++k) {
      const double target = d->mocap_pos[3 * ids.arm.mocap + k];
      EXPECT_EQ(target, push[k] > 0 ? kMocapHigh[k] : push[k] < 0 ? kMocapLow[k] : kHandInit[k]) << k;
    }
  }
}

// The fingers pushing the object across the table while they open and close: contacts happen,
// and stay far inside the model's contact, constraint-row and stack capacities (<size>).
TEST(MetaWorldReach, ContactsStayWithinTheModelsCapacities) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  const Ids ids = IdsOf(m);
  auto env = task->MakeInstance();
  mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  int max_ncon = 0, max_nefc = 0, max_stack = 0;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    core::RngStream rng = ResetStream(seed);
    env->Reset(rng, obs.data());
    for (int t = 0; t < 500; ++t) {
      const std::array<double, 3> tcp = Tcp(ids, d);
      const double target[3] = {obs[4] + 0.08 * std::sin(0.05 * t), obs[5], 0.01};
      float a[4];
      for (int k = 0; k < 3; ++k) a[k] = static_cast<float>(std::clamp(30.0 * (target[k] - tcp[k]), -1.0, 1.0));
      a[3] = (t / 40) % 2 == 0 ? -1.0f : 1.0f;
      ASSERT_FALSE(env->Step(a, obs.data()).physics_fault) << seed << " " << t;
      max_ncon = std::max(max_ncon, d->ncon);
      max_nefc = std::max(max_nefc, d->nefc);
    }
    max_stack = std::max(max_stack, d->maxuse_stack);
  }
  std::printf("most contacts %d (capacity %d), constraint rows %d (%d), stack %d (%d)\n",
              max_ncon, m.nconmax, max_nefc, m.njmax, max_stack, m.nstack);
  EXPECT_GT(max_ncon, 2);  // more than the object resting on the table
  EXPECT_LT(max_ncon, m.nconmax / 4);
  EXPECT_LT(max_nefc, m.njmax / 4);
  EXPECT_LT(max_stack, m.nstack / 8);
}

// A proportional controller on the fingertip midpoint, with the goal read from the state (the
// observation hides it): over to the goal at a safe height, then down to it. It must succeed in
// most of 20 seeds' layouts, and once it succeeds it must hold success to step 500; every
// reward matches the state.
TEST(MetaWorldReach, ScriptedReachSucceedsAndHoldsToTheLastStep) {
  auto task = MakeMujocoTask(kId);
  const mjModel& m = task->model();
  const Ids ids = IdsOf(m);
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  int succeeded_at_500 = 0, held = 0;
  double worst_final = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    core::RngStream rng = ResetStream(seed);
    env->Reset(rng, obs.data());
    const std::array<double, 3> goal = Goal(d);
    int first_success = -1;
    bool lost = false;
    double reward = -1;
    for (int t = 1; t <= 500; ++t) {
      const std::array<double, 3> tcp = Tcp(ids, d);
      std::array<double, 3> target = goal;
      if (std::hypot(goal[0] - tcp[0], goal[1] - tcp[1]) > 0.02) target[2] = std::max(goal[2], 0.15);
      float a[4];
      for (int k = 0; k < 3; ++k) a[k] = static_cast<float>(std::clamp(30.0 * (target[k] - tcp[k]), -1.0, 1.0));
      a[3] = -1.0f;  // keep the fingers open
      reward = env->Step(a, obs.data()).reward;
      const double dist = Distance(Tcp(ids, d), goal);
      ASSERT_EQ(reward, dist <= 0.05 ? 0.0 : -1.0) << seed << " " << t;
      if (reward == 0.0 && first_success < 0) first_success = t;
      if (reward != 0.0 && first_success >= 0) lost = true;
    }
    succeeded_at_500 += reward == 0.0;
    held += first_success >= 0 && !lost;
    worst_final = std::max(worst_final, Distance(Tcp(ids, d), goal));
  }
  std::printf("scripted reach: success at step 500 in %d of 20 layouts, held from the first "
              "success in %d, worst final distance %.3g m\n",
              succeeded_at_500, held, worst_final);
  EXPECT_GE(succeeded_at_500, 18);
  EXPECT_EQ(held, succeeded_at_500);
}

// VecEnv's success output (StepOutput::success) against the success recomputed from the state
// (|tcp - goal| <= 0.05) of a twin instance stepped alongside with the same reset stream and
// actions, over 520 steps: a scripted reach in envs 0 and 1 (success held to step 500), random
// actions in env 2. On step 500 the episode ends and the env is reset in the same call: the
// success reported must still be that of the episode's last state (the twin's before its reset),
// not of the new episode's first.
TEST(MetaWorldReach, VecEnvSuccessIsTheStatesSuccessIncludingTheEpisodesLastStep) {
  auto task = MakeMujocoTask(kId);
  const Ids ids = IdsOf(task->model());
  constexpr int kEnvs = 3;
  constexpr uint64_t kSeed = 9;
  VecEnv envs(task, {.num_envs = kEnvs, .seed = kSeed});
  core::ThreadPool pool(2);
  StepBuffers buf(envs);
  std::vector<uint8_t> success(kEnvs);
  StepOutput out = buf.view();
  out.success = success.data();
  std::vector<std::unique_ptr<EnvInstance>> twins;
  std::vector<core::RngStream> twin_rng;
  std::vector<std::vector<float>> twin_obs(kEnvs, std::vector<float>(39));
  for (int i = 0; i < kEnvs; ++i) {
    twins.push_back(task->MakeInstance());
    twin_rng.push_back(ResetStream(kSeed, static_cast<uint64_t>(i)));
    twins[i]->Reset(twin_rng[i], twin_obs[i].data());
  }
  envs.Reset(pool, buf.obs_view());
  ASSERT_EQ(std::memcmp(buf.obs.data(), twin_obs[0].data(), sizeof(float) * 39), 0);
  core::RngStream action_rng(kSeed, core::StreamPurpose::kTest, 3);
  std::vector<float> actions(kEnvs * 4);
  int successes = 0, successes_at_the_end = 0;
  for (int t = 1; t <= 520; ++t) {
    for (int i = 0; i < kEnvs; ++i) {
      float* a = &actions[4 * i];
      const mjData* d = DataOf(*twins[i]);
      if (i < 2) {  // the scripted reach of ScriptedReachSucceedsAndHoldsToTheLastStep
        const std::array<double, 3> tcp = Tcp(ids, d), goal = Goal(d);
        std::array<double, 3> target = goal;
        if (std::hypot(goal[0] - tcp[0], goal[1] - tcp[1]) > 0.02) target[2] = std::max(goal[2], 0.15);
        for (int k = 0; k < 3; ++k) a[k] = static_cast<float>(std::clamp(30.0 * (target[k] - tcp[k]), -1.0, 1.0));
        a[3] = -1.0f;
      } else {
        for (int k = 0; k < 4; ++k) a[k] = static_cast<float>(action_rng.Uniform(-1, 1));
      }
    }
    envs.Step(pool, {actions.data(), kEnvs, 4}, out);
    for (int i = 0; i < kEnvs; ++i) {
      twins[i]->Step(&actions[4 * i], twin_obs[i].data());
      const mjData* d = DataOf(*twins[i]);
      ASSERT_EQ(std::memcmp(&buf.final_obs[39 * i], twin_obs[i].data(), sizeof(float) * 39), 0)
          << t << " " << i;
      const bool from_state = Distance(Tcp(ids, d), Goal(d)) <= 0.05;
      EXPECT_EQ(success[i] == 1, from_state) << t << " " << i;
      successes += success[i];
      if (t == 500) {
        ASSERT_EQ(buf.truncated[i], 1) << i;
        successes_at_the_end += success[i];
        twins[i]->Reset(twin_rng[i], twin_obs[i].data());  // VecEnv's autoreset
        ASSERT_EQ(std::memcmp(&buf.obs[39 * i], twin_obs[i].data(), sizeof(float) * 39), 0) << i;
        // The new episode's first state is far from success: a success carried over from it
        // would differ from the last state's.
        EXPECT_FALSE(Distance(Tcp(ids, DataOf(*twins[i])), Goal(DataOf(*twins[i]))) <= 0.05) << i;
      }
    }
  }
  EXPECT_EQ(successes_at_the_end, 2);  // the two scripted reaches held success to step 500
  EXPECT_GT(successes, 2 * 300);
}

TEST(MetaWorldReach, HasNoTaskOptions) { mw::ExpectNoTaskOptions(kId); }

}  // namespace
}  // namespace pbac::vecenv
