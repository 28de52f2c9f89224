// Meta-World v2 drawer-close and drawer-open, sparse goal-hidden (metaworld-drawer-close,
// metaworld-drawer-open), against ../shared/spec/metaworld.md §2-§6: the model (the drawer as a
// mocap body), the reset (settling once, the layout once per seed, close's pulled-out start,
// open's stale first observation), the observation read back from the state, success and
// reward, scripted policies and fingerprints against Meta-World's own model (determinism and
// checkpoints: every task's, tests/vecenv/vec_env_test.cc).
#include <algorithm>
#include <array>
#include <cmath>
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
using mw::ResetStream;

constexpr char kClose[] = "metaworld-drawer-close";
constexpr char kOpen[] = "metaworld-drawer-open";
constexpr std::array<const char*, 2> kIds = {kClose, kOpen};

bool IsOpen(const std::string& id) { return id == kOpen; }

struct Ids {
  mw::ArmIds arm;
  int link, drawer_mocap;
};

Ids IdsOf(const mjModel& m) {
  return {mw::ArmIdsOf(m), BodyId(m, "drawer_link"), m.body_mocapid[BodyId(m, "drawer")]};
}

// The scripted policies, on the state: the handle bar's centre is xpos(drawer_link) + (0, -0.15,
// 0) (tcp = the fingertip midpoint). Gains 25 (10 for open's pull), clipped to [-1, 1].
// close (fist closed): up out of the drawer's way, over to 5 cm in front of the bar, down to its
// height, push it 10 cm further in. open (fingers open): over the bar, down with one finger on
// each side of it (tcp 1 cm in front of its centre, 4 cm below), pull the drawer to q = -0.18
// (an absolute target, 2 cm past the stop; the mocap then holds the drawer there).
std::array<float, 4> ScriptedAction(bool open, const Ids& ids, const mjData* d) {
  const std::array<double, 3> tcp = mw::Tcp(ids.arm, d);
  const double h[3] = {d->xpos[3 * ids.link], d->xpos[3 * ids.link + 1] - 0.15,
                       d->xpos[3 * ids.link + 2]};
  const double drawer_y = d->mocap_pos[3 * ids.drawer_mocap + 1];
  double target[3];
  bool pull = false;
  if (!open) {
    const bool behind = tcp[1] > h[1] - 0.03;
    if (behind && tcp[2] < h[2] + 0.09) {
      target[0] = tcp[0], target[1] = tcp[1], target[2] = h[2] + 0.15;
    } else if (behind || std::abs(tcp[0] - h[0]) > 0.01) {
      target[0] = h[0], target[1] = h[1] - 0.05, target[2] = h[2] + 0.15;
    } else if (std::abs(tcp[2] - h[2]) > 0.02) {
      target[0] = h[0], target[1] = h[1] - 0.05, target[2] = h[2];
    } else {
      target[0] = h[0], target[1] = h[1] + 0.1, target[2] = h[2];
    }
  } else {
    const double y = h[1] - 0.01;
    if (std::hypot(tcp[0] - h[0], tcp[1] - y) > 0.01 && tcp[2] > h[2] + 0.03) {
      target[0] = h[0], target[1] = y, target[2] = h[2] + 0.12;
    } else if (tcp[2] > h[2] - 0.03 && tcp[1] > h[1] - 0.03) {
      target[0] = h[0], target[1] = y, target[2] = h[2] - 0.04;
    } else {
      target[0] = h[0], target[1] = drawer_y - 0.01 - 0.18 - 0.15 - 0.036, target[2] = h[2] - 0.04;
      pull = true;
    }
  }
  std::array<float, 4> a;
  for (int k = 0; k < 3; ++k) {
    const double gain = pull && k == 1 ? 10.0 : 25.0;
    a[k] = static_cast<float>(std::clamp(gain * (target[k] - tcp[k]), -1.0, 1.0));
  }
  a[3] = open ? -1.0f : 1.0f;
  return a;
}

// The success distance recomputed from the state (§5.1).
double HandleToGoal(bool open, const Ids& ids, const mjData* d) {
  const double offset[3] = {0.0, -0.16, open ? 0.0 : 0.05};
  double sq = 0;
  for (int k = 0; k < 3; ++k) {
    const double e = d->xpos[3 * ids.link + k] + offset[k] - d->userdata[k];
    sq += e * e;
  }
  return std::sqrt(sq);
}

TEST(MetaWorldDrawer, SpecAndModel) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    mw::ExpectSawyerSpecAndModel(*task);
    const mjModel& m = task->model();
    mw::ExpectSlideScene(m, "drawer", "drawercase_link", "goal_slidey", -0.16, 0.0);
    // drawer_link's mass and inertia as Meta-World's model compiles them (MuJoCo 2.2.2).
    const int link = BodyId(m, "drawer_link");
    EXPECT_NEAR(m.body_mass[link], 0.38, 1e-12);
    EXPECT_NEAR(m.body_inertia[3 * link], 0.00392952643, 1e-11);
    EXPECT_NEAR(m.body_inertia[3 * link + 1], 0.00274958939, 1e-11);
    EXPECT_NEAR(m.body_inertia[3 * link + 2], 0.00170839036, 1e-11);
    EXPECT_NEAR(m.body_ipos[3 * link + 1], -0.0615789474, 1e-10);
    EXPECT_NEAR(m.body_ipos[3 * link + 2], -0.00210526316, 1e-10);
  }
}

// Reference values from Meta-World's own model (sawyer_xyz/sawyer_drawer.xml at fb7ee00e with its
// includes and meshes, loaded by MuJoCo 2.2.2, the weld rewritten, the drawer moved through the
// model's body_pos as Meta-World does), run through Meta-World's reset and step with the layout
// of seed 9 and the scripted policy above: 300 steps that press the fingers onto the handle,
// push or pull the drawer and hold it (close: up to 12 contacts, the fist on the handle and the
// drawer; open: 2, a finger hooked behind the bar). Ours reproduced every value below to all 9
// printed digits, at every 50th step; the tolerances leave room for another libm.
TEST(MetaWorldDrawer, RolloutFingerprintMatchesMetaWorldsModel) {
  const std::array<std::pair<const char*, std::array<mw::SlideFingerprintPoint, 4>>, 2> references = {{
      {kClose,
       {{
           {100, {0.090570043, 0.636633199, 0.153872599}, -0.050580830, 0.030714691, 8.923383226},
           {200, {0.083640871, 0.685613065, 0.141520633}, -0.003335592, -0.003158116, 8.599228072},
           {250, {0.083001633, 0.701840925, 0.126960738}, -0.002306756, -0.001720644, 8.411984496},
           {300, {0.085897959, 0.712374875, 0.127231916}, 0.001744238, -0.021305376, 8.307664255}
       }}},
      {kOpen,
       {{
           {100, {0.080278375, 0.531296720, 0.092167322}, -0.173081370, -0.022278224, 8.512098725},
           {200, {0.083201316, 0.524229960, 0.095148474}, -0.179515593, -0.000418188, 8.762333043},
           {250, {0.083013219, 0.524091024, 0.094616637}, -0.179644546, -0.000164745, 8.917717786},
           {300, {0.083160898, 0.524051042, 0.095296958}, -0.179682096, -0.000029340, 9.126575418}
       }}},
  }};
  for (const auto& [id, points] : references) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const Ids ids = IdsOf(task->model());
    auto env = task->MakeInstance();
    const mjData* d = DataOf(*env);
    std::vector<float> obs(39);
    core::RngStream rng = ResetStream(9);
    env->Reset(rng, obs.data());
    // The layouts of seed 9: x = 0.084902722726480861 (close), 0.083142290632242516 (open).
    ASSERT_NEAR(d->userdata[3], IsOpen(id) ? 0.083142290632242516 : 0.084902722726480861, 1e-17);
    mw::ExpectSlideFingerprint(*env, d, ids.arm, points,
                               [&](const mjData* x) { return ScriptedAction(IsOpen(id), ids, x); });
  }
}

// The env's reset equals Meta-World's procedure run by hand, with the drawer placed before the
// settling substeps (Meta-World's steady state: the model already holds the layout), bit for
// bit: so settling once without the layout, and open's replayed last substep, are exact.
TEST(MetaWorldDrawer, ResetEqualsTheSettlingProcedure) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const mjModel& m = task->model();
    const Ids ids = IdsOf(m);
    auto env = task->MakeInstance();
    std::vector<float> obs(39);
    core::RngStream rng = ResetStream(7);
    env->Reset(rng, obs.data());
    const mjData* a = DataOf(*env);

    DataPtr b = MakeData(m);
    mj_resetData(&m, b.get());
    for (int k = 0; k < 3; ++k) b->mocap_pos[3 * ids.drawer_mocap + k] = a->userdata[3 + k];
    mw::SettleByHand(m, b.get(), ids.arm,
                     {0.0, static_cast<double>(0.6f), static_cast<double>(0.2f)});
    if (!IsOpen(id)) {
      b->qpos[9] = -0.15;
      mj_forward(&m, b.get());
    }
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
    EXPECT_TRUE(same(a->xquat, b->xquat, 4 * m.nbody));
    EXPECT_TRUE(same(a->qacc, b->qacc, m.nv));
    EXPECT_EQ(a->ncon, b->ncon);
    if (IsOpen(id)) {
      // Stale: the hand's xpos are those of the last substep's start, not of the final qpos.
      DataPtr c = MakeData(m);
      mj_copyData(c.get(), &m, b.get());
      mj_kinematics(&m, c.get());
      EXPECT_FALSE(same(a->xpos + 3 * ids.arm.hand, c->xpos + 3 * ids.arm.hand, 3));
      EXPECT_NEAR(a->xpos[3 * ids.arm.hand], c->xpos[3 * ids.arm.hand], 2e-5);
      EXPECT_TRUE(same(a->xpos + 3 * ids.link, c->xpos + 3 * ids.link, 3));
    }
  }
}

// §4: the hand at its start pose, the fingers open, the drawer closed (open) or pulled out to
// -0.15 (close), the layout once per seed (every env index, stream, epoch and episode), inside
// its range, the goal at its offset; different seeds cover the range.
TEST(MetaWorldDrawer, ResetStartPoseAndLayoutOncePerSeed) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const Ids ids = IdsOf(task->model());
    auto env = task->MakeInstance();
    const mjData* d = DataOf(*env);
    std::vector<float> obs(39);
    double lo = 1, hi = -1;
    for (uint64_t seed = 1; seed <= 100; ++seed) {
      core::RngStream rng = ResetStream(seed);
      env->Reset(rng, obs.data());
      const double x = d->userdata[3];
      ASSERT_GE(x, -0.1);
      ASSERT_LT(x, 0.1);
      lo = std::min(lo, x);
      hi = std::max(hi, x);
      ASSERT_EQ(d->userdata[4], 0.9);
      ASSERT_EQ(d->userdata[5], 0.0);
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(d->mocap_pos[3 * ids.drawer_mocap + k], d->userdata[3 + k]);
        ASSERT_NEAR(d->xpos[3 * ids.arm.hand + k], k == 0 ? 0.0 : k == 1 ? 0.6 : 0.2, 0.01);
      }
      const double goal_y = IsOpen(id) ? 0.9 - 0.36 : 0.9 - 0.16;
      ASSERT_EQ(d->userdata[0], x);
      ASSERT_EQ(d->userdata[1], 0.9 + (IsOpen(id) ? -0.36 : -0.16));
      ASSERT_NEAR(d->userdata[1], goal_y, 1e-15);
      ASSERT_EQ(d->userdata[2], 0.09);
      if (IsOpen(id)) {
        ASSERT_NEAR(d->qpos[9], 0.0, 1e-12);  // closed, resting at its stop
      } else {
        ASSERT_EQ(d->qpos[9], -0.15);
      }
      ASSERT_GT(obs[3], 0.95f);
      // The observed handle: drawer_link + (0, -0.16, 0 or 0.05); drawer_link sits at the
      // drawer's base + (0, -0.01 + q, 0.09).
      ASSERT_NEAR(obs[4], x, 1e-7);
      ASSERT_NEAR(obs[5], 0.9 - 0.01 - 0.16 + d->qpos[9], 1e-6);
      ASSERT_NEAR(obs[6], IsOpen(id) ? 0.09 : 0.14, 1e-7);
      for (core::RngStream other :
           {ResetStream(seed, 5), core::RngStream(seed, core::StreamPurpose::kEvalEnvReset, 3),
            ResetStream(seed, (uint64_t{4} << 32) | 2), rng}) {
        std::vector<float> again(39);
        env->Reset(other, again.data());
        ASSERT_EQ(std::memcmp(obs.data(), again.data(), sizeof(float) * 39), 0) << seed;
      }
    }
    EXPECT_LT(lo, -0.09);
    EXPECT_GT(hi, 0.09);
  }
}

// One frame of the observation recomputed from the state (§3), clipped, as floats.
std::array<float, 18> FrameFromState(bool open, const Ids& ids, const mjData* d) {
  std::array<float, 18> f{};
  const std::array<float, 4> arm = mw::ArmFrameFromState(ids.arm, d);
  std::copy(arm.begin(), arm.end(), f.begin());
  const double offset[3] = {0.0, -0.16, open ? 0.0 : 0.05};
  for (int k = 0; k < 3; ++k) f[4 + k] = static_cast<float>(d->xpos[3 * ids.link + k] + offset[k]);
  for (int k = 0; k < 4; ++k) f[7 + k] = open ? static_cast<float>(d->xquat[4 * ids.link + k]) : 0.0f;
  return f;
}

// Every observation of a random rollout (pushed toward the drawer for contacts) against the
// state: the frame, the previous frame (the previous observation's first half, byte for byte),
// the hidden goal, the mocap update and gripper controls, and the reward from the state.
TEST(MetaWorldDrawer, ObservationControlAndRewardFromState) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const Ids ids = IdsOf(task->model());
    auto env = task->MakeInstance();
    mjData* d = DataOf(*env);
    core::RngStream rng = ResetStream(3);
    core::RngStream action_rng(3, core::StreamPurpose::kTest, 1);
    std::vector<float> obs(39), prev(39);
    env->Reset(rng, obs.data());
    EXPECT_EQ(std::memcmp(obs.data(), obs.data() + 18, sizeof(float) * 18), 0);
    const std::array<float, 18> first = FrameFromState(IsOpen(id), ids, d);
    for (int k = 0; k < 18; ++k) EXPECT_EQ(obs[k], first[k]) << k;
    if (IsOpen(id)) {
      EXPECT_EQ(obs[7], 1.0f);  // drawer_link's (w, x, y, z) = (1, 0, 0, 0)
    }
    int contact_steps = 0;
    for (int t = 0; t < 300; ++t) {
      prev = obs;
      std::array<double, 3> mocap_before;
      std::copy_n(d->mocap_pos + 3 * ids.arm.mocap, 3, mocap_before.begin());
      float a[4];
      for (float& x : a) x = static_cast<float>(action_rng.Uniform(-1, 1));
      if (t < 40) a[1] = 1.0f, a[2] = -0.6f;  // into the drawer
      const StepOutcome out = env->Step(a, obs.data());
      ASSERT_FALSE(out.physics_fault) << t;
      EXPECT_FALSE(out.terminated);
      contact_steps += d->ncon > 0;
      mw::ExpectArmControl(ids.arm, d, mocap_before, a, t);
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(d->mocap_pos[3 * ids.drawer_mocap + k], d->userdata[3 + k]);
      }
      const std::array<float, 18> f = FrameFromState(IsOpen(id), ids, d);
      for (int k = 0; k < 18; ++k) EXPECT_EQ(obs[k], f[k]) << t << " " << k;
      EXPECT_EQ(std::memcmp(obs.data() + 18, prev.data(), sizeof(float) * 18), 0) << t;
      for (int k = 36; k < 39; ++k) EXPECT_EQ(obs[k], 0.0f);
      const double limit = IsOpen(id) ? 0.03 : 0.065;
      EXPECT_EQ(out.reward, HandleToGoal(IsOpen(id), ids, d) <= limit ? 0.0 : -1.0) << t;
    }
    EXPECT_GT(contact_steps, 10);
  }
}

// The thresholds (§5.1) on the slide: close succeeds for q >= about -0.0315, open only at or past
// the stop, q in [-0.22, -0.16].
TEST(MetaWorldDrawer, SuccessThresholdOnTheSlide) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto task = MakeMujocoTask(id);
    const mjModel& m = task->model();
    auto env = task->MakeInstance();
    mjData* d = DataOf(*env);
    std::vector<float> obs(39);
    core::RngStream rng = ResetStream(2);
    env->Reset(rng, obs.data());
    const float action[4] = {0, 0, 0, 0};
    auto reward_at = [&](double q) {
      d->qpos[9] = q;
      mj_forward(&m, d);
      return task->AfterStep(d, PreStep{}, action, obs.data()).reward;
    };
    if (IsOpen(id)) {
      EXPECT_EQ(reward_at(0.0), -1.0);
      EXPECT_EQ(reward_at(-0.158), -1.0);
      EXPECT_EQ(reward_at(-0.1601), 0.0);
      EXPECT_EQ(reward_at(-0.19), 0.0);
      EXPECT_EQ(reward_at(-0.2199), 0.0);
      EXPECT_EQ(reward_at(-0.2201), -1.0);
    } else {
      EXPECT_EQ(reward_at(-0.15), -1.0);
      EXPECT_EQ(reward_at(-0.032), -1.0);
      EXPECT_EQ(reward_at(-0.031), 0.0);
      EXPECT_EQ(reward_at(0.0), 0.0);
    }
    for (int k = 36; k < 39; ++k) EXPECT_EQ(obs[k], 0.0f);
  }
}

// The scripted policies succeed in most of 20 seeds' layouts, hold success to step 500 once
// they have it, and every reward matches the state; the contacts they make stay far inside the
// model's capacities.
TEST(MetaWorldDrawer, ScriptedPolicySucceedsAndHoldsToTheLastStep) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    const Ids ids = IdsOf(MakeMujocoTask(id)->model());
    const double limit = IsOpen(id) ? 0.03 : 0.065;
    mw::ExpectScriptedPolicySucceedsAndHolds(
        id, [&](const mjData* d) { return ScriptedAction(IsOpen(id), ids, d); },
        [&](const mjData* d) { return HandleToGoal(IsOpen(id), ids, d) <= limit; });
  }
}

TEST(MetaWorldDrawer, HasNoTaskOptions) {
  for (const char* id : kIds) mw::ExpectNoTaskOptions(id);
}

}  // namespace
}  // namespace pbac::vecenv
