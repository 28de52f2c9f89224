// What every Meta-World task's test checks the same way (metaworld_{reach,drawer,window}_test.cc):
// the arm's ids and tcp, the reset streams, Meta-World's settling procedure run by hand, the
// arm's part of the observation and control and the absence of task options. Determinism across
// thread counts and checkpoints are every task's (tests/vecenv/vec_env_test.cc); the task's own
// parts stay in its test.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "test_util.h"
#include "vecenv/vec_env.h"

namespace pbac::vecenv::testing::metaworld {

constexpr std::array<double, 3> kMocapLow = {-0.5, 0.40, 0.05}, kMocapHigh = {0.5, 1.0, 0.5};

struct ArmIds {
  int hand, right_claw, left_claw, right_tip, left_tip, mocap;
};

inline ArmIds ArmIdsOf(const mjModel& m) {
  return {BodyId(m, "hand"),
          BodyId(m, "rightclaw"),
          BodyId(m, "leftclaw"),
          mj_name2id(&m, mjOBJ_SITE, "rightEndEffector"),
          mj_name2id(&m, mjOBJ_SITE, "leftEndEffector"),
          m.body_mocapid[BodyId(m, "mocap")]};
}

// The fingertip midpoint (Meta-World's tcp_center).
inline std::array<double, 3> Tcp(const ArmIds& ids, const mjData* d) {
  std::array<double, 3> tcp;
  for (int k = 0; k < 3; ++k) {
    tcp[k] = (d->site_xpos[3 * ids.right_tip + k] + d->site_xpos[3 * ids.left_tip + k]) / 2.0;
  }
  return tcp;
}

inline core::RngStream ResetStream(uint64_t seed, uint64_t index = 0) {
  return core::RngStream(seed, core::StreamPurpose::kEnvReset, index);
}

// Meta-World's _reset_hand on d (after mj_resetData): 50 times the mocap to hand_init with
// orientation (1, 0, 1, 0), the gripper open, 5 substeps and mj_rnePostConstraint.
inline void SettleByHand(const mjModel& m, mjData* d, const ArmIds& ids,
                         const std::array<double, 3>& hand_init) {
  for (int i = 0; i < 50; ++i) {
    std::copy(hand_init.begin(), hand_init.end(), d->mocap_pos + 3 * ids.mocap);
    const double quat[4] = {1, 0, 1, 0};
    std::copy(quat, quat + 4, d->mocap_quat + 4 * ids.mocap);
    d->ctrl[0] = -1;
    d->ctrl[1] = 1;
    for (int k = 0; k < 5; ++k) mj_step(&m, d);
    mj_rnePostConstraint(&m, d);
  }
}

// The frame's first 4 entries recomputed from the state (§3), clipped, as floats: the hand's
// xpos and the gripper opening.
inline std::array<float, 4> ArmFrameFromState(const ArmIds& ids, const mjData* d) {
  std::array<float, 4> f{};
  const double lo[3] = {-0.525, 0.348, -0.0525}, hi[3] = {0.525, 1.025, 0.7};
  for (int k = 0; k < 3; ++k) {
    f[k] = static_cast<float>(std::clamp(d->xpos[3 * ids.hand + k], lo[k], hi[k]));
  }
  double sq = 0;
  for (int k = 0; k < 3; ++k) {
    const double g = d->xpos[3 * ids.right_claw + k] - d->xpos[3 * ids.left_claw + k];
    sq += g * g;
  }
  f[3] = static_cast<float>(std::clamp(std::sqrt(sq) / 0.1, 0.0, 1.0));
  return f;
}

// After a step with action a from the mocap position mocap_before: the mocap moved by the float32
// displacement, clipped to the box, and the gripper servos got (a3, -a3).
inline void ExpectArmControl(const ArmIds& ids, const mjData* d,
                             const std::array<double, 3>& mocap_before, const float* a, int t) {
  for (int k = 0; k < 3; ++k) {
    const double expected = std::clamp(mocap_before[k] + static_cast<double>(a[k] * 0.01f),
                                       kMocapLow[k], kMocapHigh[k]);
    EXPECT_EQ(d->mocap_pos[3 * ids.mocap + k], expected) << t << " " << k;
  }
  EXPECT_EQ(d->ctrl[0], static_cast<double>(a[3])) << t;
  EXPECT_EQ(d->ctrl[1], -static_cast<double>(a[3])) << t;
}

// What every Meta-World task's spec and model share (§2, §3, §5): 39 observations, 4 actions,
// 5 substeps of 2.5 ms (80 Hz), 500 steps, PostStep kRnePostConstraintForward, success - 1
// (rewarded above -1, has_success), the two gripper servos, the solver options, the weld welding
// "mocap" to "hand" rewritten after load, room for the userdata, and the hand's xy coverage.
inline void ExpectSawyerSpecAndModel(const MujocoTask& task) {
  const TaskSpec& s = task.spec();
  EXPECT_EQ(s.obs_dim, 39);
  EXPECT_EQ(s.act_dim, 4);
  EXPECT_EQ(s.frame_skip, 5);
  EXPECT_DOUBLE_EQ(s.timestep, 0.0025);
  EXPECT_DOUBLE_EQ(s.dt(), 0.0125);
  EXPECT_EQ(s.max_episode_steps, 500);
  EXPECT_EQ(s.post_step, PostStep::kRnePostConstraintForward);
  EXPECT_EQ(s.rewarded_above, -1.0);
  EXPECT_TRUE(s.has_success);
  const mjModel& m = task.model();
  EXPECT_EQ(m.nu, 2);
  EXPECT_GE(m.nuserdata, 27);
  EXPECT_EQ(m.opt.integrator, mjINT_EULER);
  EXPECT_EQ(m.opt.solver, mjSOL_NEWTON);
  EXPECT_EQ(m.opt.jacobian, mjJAC_DENSE);
  EXPECT_EQ(m.opt.cone, mjCONE_ELLIPTIC);
  EXPECT_EQ(m.opt.iterations, 50);
  EXPECT_DOUBLE_EQ(m.opt.tolerance, 1e-10);
  // The weld, rewritten after load: anchor 0, relative pose identity, torquescale 1.
  ASSERT_EQ(m.neq, 1);
  EXPECT_EQ(m.eq_type[0], mjEQ_WELD);
  EXPECT_EQ(m.eq_obj1id[0], BodyId(m, "mocap"));
  EXPECT_EQ(m.eq_obj2id[0], BodyId(m, "hand"));
  const double weld[11] = {0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1};
  for (int i = 0; i < 11; ++i) EXPECT_EQ(m.eq_data[i], weld[i]) << i;
  EXPECT_DOUBLE_EQ(m.eq_solref[0], 0.02);
  EXPECT_DOUBLE_EQ(m.eq_solref[1], 1.0);
  // Coverage: the hand's x and y over the mocap box.
  EXPECT_EQ(s.coverage.x.source, CoverageAxis::Source::kBodyPos);
  EXPECT_EQ(s.coverage.x.index, BodyId(m, "hand"));
  EXPECT_EQ(s.coverage.x.component, 0);
  EXPECT_EQ(s.coverage.y.component, 1);
  EXPECT_DOUBLE_EQ(s.coverage.x.min, -0.5);
  EXPECT_DOUBLE_EQ(s.coverage.x.max, 0.5);
  EXPECT_DOUBLE_EQ(s.coverage.y.min, 0.4);
  EXPECT_DOUBLE_EQ(s.coverage.y.max, 1.0);
}

// A drawer or window scene (§6.6): nq = nv = 10, two mocap bodies; `object_body` a mocap body
// with weld id 0 as a static body (so contact filtering is the original's), `fixed_child` welded
// to it, and the slide `slide_joint` at qpos[9] with the original's range [lo, hi], damping 2 and
// armature 0.001.
inline void ExpectSlideScene(const mjModel& m, const char* object_body, const char* fixed_child,
                             const char* slide_joint, double lo, double hi) {
  EXPECT_EQ(m.nq, 10);
  EXPECT_EQ(m.nv, 10);
  EXPECT_EQ(m.nmocap, 2);
  const int object = BodyId(m, object_body);
  EXPECT_GE(m.body_mocapid[object], 0);
  EXPECT_EQ(m.body_weldid[object], 0);
  EXPECT_EQ(m.body_weldid[BodyId(m, fixed_child)], 0);
  const int slide = mj_name2id(&m, mjOBJ_JOINT, slide_joint);
  ASSERT_GE(slide, 0);
  EXPECT_EQ(m.jnt_type[slide], mjJNT_SLIDE);
  EXPECT_EQ(m.jnt_qposadr[slide], 9);
  EXPECT_EQ(m.jnt_limited[slide], 1);
  EXPECT_DOUBLE_EQ(m.jnt_range[2 * slide], lo);
  EXPECT_DOUBLE_EQ(m.jnt_range[2 * slide + 1], hi);
  EXPECT_DOUBLE_EQ(m.dof_damping[9], 2.0);
  EXPECT_DOUBLE_EQ(m.dof_armature[9], 0.001);
}

// A point of a slide scene's scripted rollout recorded on Meta-World's own model: after `step`
// steps, the hand's position, the slide's qpos[9] and qvel[9], and sum |qpos[0..8]| of the arm.
struct SlideFingerprintPoint {
  int step;
  double hand[3], slide, slide_vel, sum_abs_arm_qpos;
};

// Steps env (already reset; d its data) with policy(d) and compares each point: the hand and
// the slide to 1e-7, its velocity and the arm's sum to 1e-6.
template <typename Policy, size_t N>
void ExpectSlideFingerprint(EnvInstance& env, const mjData* d, const ArmIds& ids,
                            const std::array<SlideFingerprintPoint, N>& points, Policy policy) {
  std::vector<float> obs(39);
  int t = 0;
  for (const SlideFingerprintPoint& p : points) {
    for (; t < p.step; ++t) {
      const std::array<float, 4> a = policy(d);
      ASSERT_FALSE(env.Step(a.data(), obs.data()).physics_fault) << t;
    }
    SCOPED_TRACE(t);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(d->xpos[3 * ids.hand + k], p.hand[k], 1e-7) << k;
    EXPECT_NEAR(d->qpos[9], p.slide, 1e-7);
    EXPECT_NEAR(d->qvel[9], p.slide_vel, 1e-6);
    double sum = 0;
    for (int i = 0; i < 9; ++i) sum += std::abs(d->qpos[i]);
    EXPECT_NEAR(sum, p.sum_abs_arm_qpos, 1e-6);
  }
}

// A scripted policy run on the layouts of seeds 1..20, 500 steps each: it succeeds at step 500
// in at least 18, holds success from its first success to the end wherever it succeeds, every
// reward is success_from_state(d) ? 0 : -1, and the contacts, constraint rows and stack it needs
// stay far inside the model's capacities. policy(d) gives the action in state d.
template <typename Policy, typename SuccessFromState>
void ExpectScriptedPolicySucceedsAndHolds(const char* id, Policy policy,
                                          SuccessFromState success_from_state) {
  auto task = MakeMujocoTask(id);
  const mjModel& m = task->model();
  auto env = task->MakeInstance();
  const mjData* d = DataOf(*env);
  std::vector<float> obs(39);
  constexpr int kSeeds = 20;
  int succeeded_at_500 = 0, held = 0, max_ncon = 0, max_nefc = 0, max_stack = 0;
  double first_sum = 0;
  for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
    core::RngStream rng = ResetStream(seed);
    env->Reset(rng, obs.data());
    int first_success = -1;
    bool lost = false;
    double reward = -1;
    for (int t = 1; t <= 500; ++t) {
      const std::array<float, 4> a = policy(d);
      const StepOutcome out = env->Step(a.data(), obs.data());
      ASSERT_FALSE(out.physics_fault) << seed << " " << t;
      reward = out.reward;
      ASSERT_EQ(reward, success_from_state(d) ? 0.0 : -1.0) << seed << " " << t;
      if (reward == 0.0 && first_success < 0) first_success = t;
      if (reward != 0.0 && first_success >= 0) lost = true;
      max_ncon = std::max(max_ncon, d->ncon);
      max_nefc = std::max(max_nefc, d->nefc);
    }
    max_stack = std::max(max_stack, d->maxuse_stack);
    succeeded_at_500 += reward == 0.0;
    held += first_success >= 0 && !lost;
    first_sum += first_success;
  }
  std::printf("%s scripted: success at step 500 in %d of %d layouts, held from the first "
              "success in %d, mean first success step %.0f; most contacts %d (capacity %d), "
              "rows %d (%d), stack %d (%d)\n",
              id, succeeded_at_500, kSeeds, held, first_sum / kSeeds, max_ncon, m.nconmax,
              max_nefc, m.njmax, max_stack, m.nstack);
  EXPECT_GE(succeeded_at_500, 18);
  EXPECT_EQ(held, succeeded_at_500);
  EXPECT_LT(max_ncon, m.nconmax / 4);
  EXPECT_LT(max_nefc, m.njmax / 4);
  EXPECT_LT(max_stack, m.nstack / 8);
}

inline void ExpectNoTaskOptions(const char* id) {
  EXPECT_THROW(MakeTask(id, {.delay = 1.0}), core::Error);
  EXPECT_THROW(MakeTask(id, {.ctrl_cost_weight = 0.1}), core::Error);
}

}  // namespace pbac::vecenv::testing::metaworld
