// What every Meta-World task's test checks the same way (metaworld_{reach,drawer,window}_test.cc):
// the arm's ids and tcp, the reset streams, Meta-World's settling procedure run by hand, the
// arm's part of the observation and control, determinism across thread counts, checkpoints and
// the absence of task options. The task's own parts stay in its test.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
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

// Six envs, 200 random steps (the first 50 with a[toward_axis] = toward_value, to reach the
// task's object), on 1 and 2 threads: the observations, rewards and ends are byte-identical.
inline void ExpectByteIdenticalAcrossThreadCounts(const char* id, int toward_axis = -1,
                                                  float toward_value = 0.0f) {
  auto task = MakeTask(id);
  auto run = [&](int threads) {
    VecEnv envs(task, {.num_envs = 6, .seed = 11});
    core::ThreadPool pool(threads);
    StepBuffers buf(envs);
    std::vector<float> actions(6 * 4), trace;
    core::RngStream action_rng(11, core::StreamPurpose::kTest, 2);
    envs.Reset(pool, buf.obs_view());
    trace.insert(trace.end(), buf.obs.begin(), buf.obs.end());
    for (int t = 0; t < 200; ++t) {
      for (int i = 0; i < 6 * 4; ++i) {
        actions[i] = static_cast<float>(action_rng.Uniform(-1.2, 1.2));
        if (i % 4 == toward_axis && t < 50) actions[i] = toward_value;
      }
      envs.Step(pool, {actions.data(), 6, 4}, buf.view());
      trace.insert(trace.end(), buf.obs.begin(), buf.obs.end());
      trace.insert(trace.end(), buf.reward.begin(), buf.reward.end());
      for (int i = 0; i < 6; ++i) {
        trace.push_back(static_cast<float>(buf.truncated[i] + 2 * buf.terminated[i]));
      }
    }
    return trace;
  };
  const std::vector<float> one = run(1), two = run(2);
  ASSERT_EQ(one.size(), two.size());
  EXPECT_EQ(std::memcmp(one.data(), two.data(), sizeof(float) * one.size()), 0);
}

// SaveState / LoadState right after a reset, mid-episode and right after the time-limit
// autoreset: the loaded VecEnv holds the same mocap targets (the arm's and any mocap object's),
// state, kinematics (a reset's stale ones included) and warm start, and continues
// byte-identically.
inline void ExpectCheckpointContinuesByteIdentically(const char* id) {
  const auto path = std::filesystem::temp_directory_path() /
                    fmt::format("pbac_metaworld_ckpt_{}_{}.pbac", id, ::getpid());
  auto task = MakeTask(id);
  const auto* mujoco = dynamic_cast<const MujocoTask*>(task.get());
  ASSERT_NE(mujoco, nullptr);
  const mjModel& m = mujoco->model();
  for (const int save_at : {0, 120, 500}) {
    SCOPED_TRACE(save_at);
    constexpr int kEnvs = 3;
    VecEnv a(task, {.num_envs = kEnvs, .seed = 5});
    core::ThreadPool one(1), two(2);
    StepBuffers buf_a(a);
    std::vector<float> actions(kEnvs * 4);
    core::RngStream action_rng(5, core::StreamPurpose::kTest, 3);
    a.Reset(one, buf_a.obs_view());
    for (int t = 0; t < save_at; ++t) {
      for (float& x : actions) x = static_cast<float>(action_rng.Uniform(-1, 1));
      a.Step(one, {actions.data(), kEnvs, 4}, buf_a.view());
    }
    if (save_at == 500) {
      EXPECT_TRUE(buf_a.truncated[0]);
    }
    core::CheckpointWriter w;
    a.SaveState(w, "envs");
    w.Commit(path);
    VecEnv b(task, {.num_envs = kEnvs, .seed = 5});
    StepBuffers buf_b(b);
    b.Reset(two, buf_b.obs_view());
    EXPECT_EQ(b.LoadState(core::CheckpointReader::Open(path), "envs"), 0);
    for (int i = 0; i < kEnvs; ++i) {
      const mjData* da = DataOf(a.env(i));
      const mjData* db = DataOf(b.env(i));
      EXPECT_EQ(std::memcmp(da->mocap_pos, db->mocap_pos, sizeof(mjtNum) * 3 * m.nmocap), 0);
      EXPECT_EQ(std::memcmp(da->qpos, db->qpos, sizeof(mjtNum) * m.nq), 0);
      EXPECT_EQ(std::memcmp(da->xpos, db->xpos, sizeof(mjtNum) * 3 * m.nbody), 0);
      EXPECT_EQ(std::memcmp(da->qacc_warmstart, db->qacc_warmstart, sizeof(mjtNum) * m.nv), 0);
    }
    std::vector<float> trace_a, trace_b;
    for (int t = 0; t < 60; ++t) {
      for (float& x : actions) x = static_cast<float>(action_rng.Uniform(-1, 1));
      a.Step(one, {actions.data(), kEnvs, 4}, buf_a.view());
      b.Step(two, {actions.data(), kEnvs, 4}, buf_b.view());
      trace_a.insert(trace_a.end(), buf_a.obs.begin(), buf_a.obs.end());
      trace_b.insert(trace_b.end(), buf_b.obs.begin(), buf_b.obs.end());
      trace_a.insert(trace_a.end(), buf_a.reward.begin(), buf_a.reward.end());
      trace_b.insert(trace_b.end(), buf_b.reward.begin(), buf_b.reward.end());
    }
    ASSERT_EQ(trace_a.size(), trace_b.size());
    EXPECT_EQ(std::memcmp(trace_a.data(), trace_b.data(), sizeof(float) * trace_a.size()), 0);
  }
  std::filesystem::remove(path);
}

inline void ExpectNoTaskOptions(const char* id) {
  EXPECT_THROW(MakeTask(id, {.delay = 1.0}), core::Error);
  EXPECT_THROW(MakeTask(id, {.ctrl_cost_weight = 0.1}), core::Error);
}

}  // namespace pbac::vecenv::testing::metaworld
