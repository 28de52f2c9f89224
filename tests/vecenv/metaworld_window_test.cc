// Meta-World v2 window-open and window-close, sparse goal-hidden (metaworld-window-open,
// metaworld-window-close), against ../shared/spec/metaworld.md §2-§6: the model (the window as a
// mocap body), the reset (settling once, the layout once per seed, the slide written without a
// forward, so close's first observed handle is stale), the observation read back from the state,
// success and reward, scripted policies and fingerprints against Meta-World's own model
// (determinism and checkpoints: every task's, tests/vecenv/vec_env_test.cc).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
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

constexpr char kOpen[] = "metaworld-window-open";
constexpr char kClose[] = "metaworld-window-close";
constexpr std::array<const char*, 2> kIds = {kOpen, kClose};
// float32 in Meta-World's window tasks.
constexpr std::array<double, 3> kHandInit = {0.0, static_cast<double>(0.4f),
                                             static_cast<double>(0.2f)};

bool IsOpen(const std::string& id) { return id == kOpen; }

struct Ids {
  mw::ArmIds arm;
  int sash, handle_site, window_mocap;
};

Ids IdsOf(const mjModel& m, bool open) {
  return {mw::ArmIdsOf(m), BodyId(m, "windowb_a"),
          mj_name2id(&m, mjOBJ_SITE, open ? "handleOpenStart" : "handleCloseStart"),
          m.body_mocapid[BodyId(m, "window")]};
}

// The scripted policies, on the state: the handle bar's centre is xpos(windowb_a) + (-0.014,
// -0.095, 0) (tcp = the fingertip midpoint), the fist closed. Over to 3 cm beside the bar (left
// of it to open, right of it to close) 15 cm above it, down to its height, then push it in x to
// 2 cm (open) or 3 cm (close) past the slide's stop, an absolute target at which the mocap then
// holds the sash against the stop. Gain 25, clipped to [-1, 1].
std::array<float, 4> ScriptedAction(bool open, const Ids& ids, const mjData* d) {
  const std::array<double, 3> tcp = mw::Tcp(ids.arm, d);
  const double h[3] = {d->xpos[3 * ids.sash] - 0.014, d->xpos[3 * ids.sash + 1] - 0.095,
                       d->xpos[3 * ids.sash + 2]};
  const double side = open ? -0.03 : 0.03;
  const double beside[2] = {h[0] + side, h[1]};
  const double window_x = d->mocap_pos[3 * ids.window_mocap];
  double target[3];
  if (std::hypot(tcp[0] - beside[0], tcp[1] - beside[1]) > 0.02) {
    target[0] = beside[0], target[1] = beside[1], target[2] = h[2] + 0.15;
  } else if (std::abs(tcp[2] - h[2]) > 0.02 && std::abs(tcp[0] - beside[0]) < 0.02) {
    target[0] = beside[0], target[1] = beside[1], target[2] = h[2];
  } else {
    target[0] = window_x - 0.014 + side + (open ? 0.22 : -0.03);
    target[1] = beside[1], target[2] = h[2];
  }
  std::array<float, 4> a;
  for (int k = 0; k < 3; ++k) {
    a[k] = static_cast<float>(std::clamp(25.0 * (target[k] - tcp[k]), -1.0, 1.0));
  }
  a[3] = 1.0f;
  return a;
}

// The success distance recomputed from the state (§5.1): x only.
double HandleToGoalX(const Ids& ids, const mjData* d) {
  return std::abs(d->site_xpos[3 * ids.handle_site] - d->userdata[0]);
}

TEST(MetaWorldWindow, SpecAndModel) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    mw::ExpectSawyerSpecAndModel(*task);
    const mjModel& m = task->model();
    mw::ExpectSlideScene(m, "window", "windowb_b", "window_slide", 0.0, 0.2);
    EXPECT_EQ(m.jnt_axis[3 * mj_name2id(&m, mjOBJ_JOINT, "window_slide")], 1.0);
    // windowb_a's mass, inertia and inertial frame as Meta-World's model compiles them (MuJoCo
    // 2.2.2; all 12 printed digits agreed).
    const int sash = BodyId(m, "windowb_a");
    EXPECT_NEAR(m.body_mass[sash], 0.637786897721, 1e-11);
    EXPECT_NEAR(m.body_inertia[3 * sash], 0.00946201125717, 1e-13);
    EXPECT_NEAR(m.body_inertia[3 * sash + 1], 0.00621190400913, 1e-13);
    EXPECT_NEAR(m.body_inertia[3 * sash + 2], 0.00368036457601, 1e-13);
    EXPECT_NEAR(m.body_ipos[3 * sash], -0.0867691336493, 1e-12);
    EXPECT_NEAR(m.body_ipos[3 * sash + 1], -0.0188687233907, 1e-12);
    EXPECT_NEAR(m.body_ipos[3 * sash + 2], 0.0, 1e-12);
    EXPECT_NEAR(m.body_iquat[4 * sash], 0.731698584, 1e-8);
    EXPECT_NEAR(m.body_iquat[4 * sash + 3], 0.681628332, 1e-8);
  }
}

// Reference values from Meta-World's own model (sawyer_xyz/sawyer_window_horizontal.xml at
// fb7ee00e with its includes and meshes, loaded by MuJoCo 2.2.2, the weld rewritten, the window
// moved through the model's body_pos as Meta-World does), run through Meta-World's reset and step
// with the layout of seed 9 and the scripted policy above: 300 steps that bring the fist beside
// the handle, push the sash to its stop and hold it there (up to 12 contacts). Ours reproduced
// every value below to all 9 printed digits, at every 50th step; the tolerances leave room for
// another libm.
TEST(MetaWorldWindow, RolloutFingerprintMatchesMetaWorldsModel) {
  struct Reference {
    const char* id;
    double layout_x, layout_y;
    std::array<mw::SlideFingerprintPoint, 4> points;
  };
  const std::array<Reference, 2> references = {{
      {kOpen,
       -0.079057809518546643,
       0.71716841022976241,
       {{
           {100, {0.086946740, 0.618420320, 0.204977672}, 0.201175848, 0.000383534, 9.283969954},
           {200, {0.090663341, 0.617237190, 0.205631417}, 0.201583769, 0.000253507, 9.241459978},
           {250, {0.091573334, 0.616906550, 0.204116098}, 0.201739958, 0.000215271, 9.228008157},
           {300, {0.092168329, 0.616814910, 0.205191917}, 0.201855787, 0.000006006, 9.225774957}
       }}},
      {kClose,
       0.0,
       0.80205051767805224,
       {{
           {100, {0.004596763, 0.703306995, 0.244607381}, -0.001280922, -0.000718543, 9.199821724},
           {200, {-0.000204395, 0.701453548, 0.244910326}, -0.002050291, -0.000014033, 9.269856825},
           {250, {-0.000190065, 0.701645204, 0.244695450}, -0.002050823, -0.000000331, 9.266499266},
           {300, {-0.000181369, 0.701862790, 0.245286465}, -0.002050841, 0.000000023, 9.266488282}
       }}},
  }};
  for (const Reference& r : references) {
    SCOPED_TRACE(r.id);
    auto task = MakeMujocoTask(r.id);
    const Ids ids = IdsOf(task->model(), IsOpen(r.id));
    auto env = task->MakeInstance();
    const mjData* d = DataOf(*env);
    std::vector<float> obs(39);
    core::RngStream rng = mw::ResetStream(9);
    env->Reset(rng, obs.data());
    ASSERT_NEAR(d->userdata[3], r.layout_x, 1e-17);
    ASSERT_NEAR(d->userdata[4], r.layout_y, 1e-17);
    mw::ExpectSlideFingerprint(*env, d, ids.arm, r.points,
                               [&](const mjData* x) { return ScriptedAction(IsOpen(r.id), ids, x); });
  }
}

// The env's reset equals Meta-World's procedure run by hand, with the window placed before the
// settling substeps (Meta-World's steady state: the model already holds the layout) and the
// slide written afterwards without a forward, bit for bit: so settling once without the layout,
// and the replayed last substep, are exact. The kinematics are those of the last substep's
// start: the hand's are stale, and close's handle is where a closed sash puts it.
TEST(MetaWorldWindow, ResetEqualsTheSettlingProcedure) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const mjModel& m = task->model();
    const Ids ids = IdsOf(m, IsOpen(id));
    auto env = task->MakeInstance();
    std::vector<float> obs(39);
    core::RngStream rng = mw::ResetStream(7);
    env->Reset(rng, obs.data());
    const mjData* a = DataOf(*env);

    DataPtr b = MakeData(m);
    mj_resetData(&m, b.get());
    for (int k = 0; k < 3; ++k) b->mocap_pos[3 * ids.window_mocap + k] = a->userdata[3 + k];
    mw::SettleByHand(m, b.get(), ids.arm, kHandInit);
    b->qpos[9] = IsOpen(id) ? 0.0 : 0.2;
    const auto same = [](const mjtNum* x, const mjtNum* y, int n) {
      return std::memcmp(x, y, sizeof(mjtNum) * n) == 0;
    };
    EXPECT_EQ(a->time, b->time);
    EXPECT_TRUE(same(a->qpos, b->qpos, m.nq));
    EXPECT_TRUE(same(a->qvel, b->qvel, m.nv));
    EXPECT_TRUE(same(a->qacc_warmstart, b->qacc_warmstart, m.nv));
    EXPECT_TRUE(same(a->mocap_pos, b->mocap_pos, 3 * m.nmocap));
    EXPECT_TRUE(same(a->mocap_quat, b->mocap_quat, 4 * m.nmocap));
    EXPECT_TRUE(same(a->xpos, b->xpos, 3 * m.nbody));
    EXPECT_TRUE(same(a->site_xpos, b->site_xpos, 3 * m.nsite));
    EXPECT_TRUE(same(a->qacc, b->qacc, m.nv));
    EXPECT_EQ(a->ncon, b->ncon);
    DataPtr c = MakeData(m);
    mj_copyData(c.get(), &m, b.get());
    mj_kinematics(&m, c.get());
    EXPECT_FALSE(same(a->xpos + 3 * ids.arm.hand, c->xpos + 3 * ids.arm.hand, 3));
    EXPECT_NEAR(a->xpos[3 * ids.arm.hand], c->xpos[3 * ids.arm.hand], 2e-5);
    const double stale_x = a->site_xpos[3 * ids.handle_site];
    const double current_x = c->site_xpos[3 * ids.handle_site];
    EXPECT_NEAR(current_x - stale_x, IsOpen(id) ? 0.0 : 0.2, 1e-12);
    EXPECT_EQ(obs[4], static_cast<float>(stale_x));
  }
}

// §4: the hand at its start pose, the fingers open, the sash closed (open) or open at 0.2
// (close), the layout once per seed (every env index, stream, epoch and episode), inside its
// range, the goal at its offset; different seeds cover the range.
TEST(MetaWorldWindow, ResetStartPoseAndLayoutOncePerSeed) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    const bool open = IsOpen(id);
    auto task = MakeMujocoTask(id);
    const Ids ids = IdsOf(task->model(), open);
    auto env = task->MakeInstance();
    const mjData* d = DataOf(*env);
    std::vector<float> obs(39);
    double lo[2] = {1, 1}, hi[2] = {-1, -1};
    for (uint64_t seed = 1; seed <= 100; ++seed) {
      core::RngStream rng = mw::ResetStream(seed);
      env->Reset(rng, obs.data());
      const double x = d->userdata[3], y = d->userdata[4], z = d->userdata[5];
      if (open) {
        ASSERT_GE(x, -0.1);
        ASSERT_LT(x, 0.1);
        ASSERT_GE(y, 0.7);
        ASSERT_LT(y, 0.9);
        ASSERT_EQ(z, 0.16);
      } else {
        ASSERT_EQ(x, 0.0);
        ASSERT_GE(y, 0.75);
        ASSERT_LT(y, 0.9);
        ASSERT_EQ(z, 0.2);
      }
      lo[0] = std::min(lo[0], x), hi[0] = std::max(hi[0], x);
      lo[1] = std::min(lo[1], y), hi[1] = std::max(hi[1], y);
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(d->mocap_pos[3 * ids.window_mocap + k], d->userdata[3 + k]);
        ASSERT_NEAR(d->xpos[3 * ids.arm.hand + k], kHandInit[k], 0.01);
      }
      ASSERT_EQ(d->userdata[0], open ? x + 0.2 : x);
      ASSERT_EQ(d->userdata[1], y);
      ASSERT_EQ(d->userdata[2], z);
      ASSERT_EQ(d->qpos[9], open ? 0.0 : 0.2);
      ASSERT_GT(obs[3], 0.95f);
      // The observed handle: the sash's site, with the slide at 0 in the kinematics.
      ASSERT_NEAR(obs[4], x + (open ? -0.04 : 0.01), 1e-7);
      ASSERT_NEAR(obs[5], y - 0.095, 1e-7);
      ASSERT_NEAR(obs[6], z, 1e-7);
      for (int k = 7; k < 18; ++k) ASSERT_EQ(obs[k], 0.0f);
      for (core::RngStream other :
           {mw::ResetStream(seed, 5), core::RngStream(seed, core::StreamPurpose::kEvalEnvReset, 3),
            mw::ResetStream(seed, (uint64_t{4} << 32) | 2), rng}) {
        std::vector<float> again(39);
        env->Reset(other, again.data());
        ASSERT_EQ(std::memcmp(obs.data(), again.data(), sizeof(float) * 39), 0) << seed;
      }
    }
    if (open) {
      EXPECT_LT(lo[0], -0.08);
      EXPECT_GT(hi[0], 0.08);
    }
    EXPECT_LT(lo[1], open ? 0.72 : 0.77);
    EXPECT_GT(hi[1], 0.88);
  }
}

// Every observation of a random rollout (pushed toward the window for contacts) against the
// state: the frame, the previous frame (the previous observation's first half, byte for byte),
// the hidden goal, the mocap update and gripper controls, and the reward from the state.
TEST(MetaWorldWindow, ObservationControlAndRewardFromState) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const Ids ids = IdsOf(task->model(), IsOpen(id));
    auto env = task->MakeInstance();
    mjData* d = DataOf(*env);
    core::RngStream rng = mw::ResetStream(3);
    core::RngStream action_rng(3, core::StreamPurpose::kTest, 1);
    std::vector<float> obs(39), prev(39);
    env->Reset(rng, obs.data());
    EXPECT_EQ(std::memcmp(obs.data(), obs.data() + 18, sizeof(float) * 18), 0);
    int contact_steps = 0;
    for (int t = 0; t < 300; ++t) {
      prev = obs;
      std::array<double, 3> mocap_before;
      std::copy_n(d->mocap_pos + 3 * ids.arm.mocap, 3, mocap_before.begin());
      float a[4];
      for (float& x : a) x = static_cast<float>(action_rng.Uniform(-1, 1));
      if (t < 40) a[1] = 1.0f, a[2] = -0.1f;  // into the window
      const StepOutcome out = env->Step(a, obs.data());
      ASSERT_FALSE(out.physics_fault) << t;
      EXPECT_FALSE(out.terminated);
      contact_steps += d->ncon > 0;
      mw::ExpectArmControl(ids.arm, d, mocap_before, a, t);
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(d->mocap_pos[3 * ids.window_mocap + k], d->userdata[3 + k]);
      }
      const std::array<float, 4> arm = mw::ArmFrameFromState(ids.arm, d);
      for (int k = 0; k < 4; ++k) EXPECT_EQ(obs[k], arm[k]) << t << " " << k;
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(obs[4 + k], static_cast<float>(d->site_xpos[3 * ids.handle_site + k])) << t;
      }
      for (int k = 7; k < 18; ++k) EXPECT_EQ(obs[k], 0.0f);
      EXPECT_EQ(std::memcmp(obs.data() + 18, prev.data(), sizeof(float) * 18), 0) << t;
      for (int k = 36; k < 39; ++k) EXPECT_EQ(obs[k], 0.0f);
      EXPECT_EQ(out.reward, HandleToGoalX(ids, d) <= 0.05 ? 0.0 : -1.0) << t;
    }
    EXPECT_GT(contact_steps, 10);
  }
}

// The thresholds (§5.1) on the slide: open succeeds for q >= 0.19, close for q <= 0.04.
TEST(MetaWorldWindow, SuccessThresholdOnTheSlide) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const mjModel& m = task->model();
    auto env = task->MakeInstance();
    mjData* d = DataOf(*env);
    std::vector<float> obs(39);
    core::RngStream rng = mw::ResetStream(2);
    env->Reset(rng, obs.data());
    const float action[4] = {0, 0, 0, 0};
    auto reward_at = [&](double q) {
      d->qpos[9] = q;
      mj_forward(&m, d);
      return task->AfterStep(d, PreStep{}, action, obs.data()).reward;
    };
    if (IsOpen(id)) {
      EXPECT_EQ(reward_at(0.0), -1.0);
      EXPECT_EQ(reward_at(0.1899), -1.0);
      EXPECT_EQ(reward_at(0.1901), 0.0);
      EXPECT_EQ(reward_at(0.2), 0.0);
    } else {
      EXPECT_EQ(reward_at(0.2), -1.0);
      EXPECT_EQ(reward_at(0.0401), -1.0);
      EXPECT_EQ(reward_at(0.0399), 0.0);
      EXPECT_EQ(reward_at(0.0), 0.0);
    }
    for (int k = 36; k < 39; ++k) EXPECT_EQ(obs[k], 0.0f);
  }
}

// The scripted policies succeed in most of 20 seeds' layouts, hold success to step 500 once
// they have it, and every reward matches the state; the contacts they make stay far inside the
// model's capacities.
TEST(MetaWorldWindow, ScriptedPolicySucceedsAndHoldsToTheLastStep) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    const Ids ids = IdsOf(MakeMujocoTask(id)->model(), IsOpen(id));
    mw::ExpectScriptedPolicySucceedsAndHolds(
        id, [&](const mjData* d) { return ScriptedAction(IsOpen(id), ids, d); },
        [&](const mjData* d) { return HandleToGoalX(ids, d) <= 0.05; });
  }
}

TEST(MetaWorldWindow, HasNoTaskOptions) {
  for (const char* id : kIds) mw::ExpectNoTaskOptions(id);
}

}  // namespace
}  // namespace pbac::vecenv
