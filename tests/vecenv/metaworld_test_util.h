// What every Meta-World task's test checks the same way (metaworld_{reach,drawer,window}_test.cc):
// the arm's ids and tcp, the reset streams, Meta-World's settling procedure run by hand, the
// arm's part of the observation and control and the absence of task options. Determinism across
// thread counts and checkpoints are every task's (tests/vecenv/vec_env_test.cc); the task's own
// parts stay in its test.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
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

inline void ExpectNoTaskOptions(const char* id) {
  EXPECT_THROW(MakeTask(id, {.delay = 1.0}), core::Error);
  EXPECT_THROW(MakeTask(id, {.ctrl_cost_weight = 0.1}), core::Error);
}

}  // namespace pbac::vecenv::testing::metaworld
