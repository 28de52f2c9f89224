// bench::RawPhysicsLoop is a fair baseline only if it steps the very states the VecEnv steps:
// after every iteration (VecEnv step, raw step, FollowEpisodeEnds), each spare mjData must equal
// its env's data bit for bit, across episode ends and autoresets.
#include "bench/raw_physics.h"

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "vecenv/registry.h"

namespace pbac::bench {
namespace {

bool SameDoubles(const double* a, const double* b, int n) {
  return std::memcmp(a, b, sizeof(double) * n) == 0;
}

// Steps `iterations` times with uniform actions in [-1.2, 1.2] (some clipped), checking the
// mirror after each; returns how many episodes ended, so callers can require some.
int64_t RunMirrored(const std::string& task_id, int num_envs, int threads, int iterations) {
  auto task = vecenv::MakeTask(task_id);
  const int act_dim = task->spec().act_dim;
  core::ThreadPool pool(threads);
  vecenv::VecEnv envs(task, {.num_envs = num_envs, .seed = 3});
  vecenv::StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  RawPhysicsLoop raw(envs);
  const mjModel& m = static_cast<const vecenv::MujocoTask&>(*task).model();
  std::vector<float> actions(static_cast<size_t>(num_envs) * act_dim);
  core::RngStream rng(5, core::StreamPurpose::kTest, 0);
  for (int it = 0; it < iterations; ++it) {
    for (float& a : actions) a = static_cast<float>(rng.Uniform(-1.2, 1.2));
    // Alternate the order, as the benchmarks do.
    if (it % 2 == 0) raw.Step(pool, actions.data());
    envs.Step(pool, {actions.data(), num_envs, act_dim}, buf.view());
    if (it % 2 == 1) raw.Step(pool, actions.data());
    raw.FollowEpisodeEnds(buf.view());
    for (int i = 0; i < num_envs; ++i) {
      const mjData& ours = *static_cast<vecenv::MujocoEnvInstance&>(envs.env(i)).data();
      const mjData& mirror = raw.data(i);
      const bool same = ours.time == mirror.time && SameDoubles(ours.qpos, mirror.qpos, m.nq) &&
                        SameDoubles(ours.qvel, mirror.qvel, m.nv) &&
                        SameDoubles(ours.act, mirror.act, m.na) &&
                        SameDoubles(ours.ctrl, mirror.ctrl, m.nu) &&
                        SameDoubles(ours.qacc_warmstart, mirror.qacc_warmstart, m.nv) &&
                        SameDoubles(ours.mocap_pos, mirror.mocap_pos, 3 * m.nmocap) &&
                        SameDoubles(ours.mocap_quat, mirror.mocap_quat, 4 * m.nmocap);
      if (!same) {
        ADD_FAILURE() << task_id << ": env " << i << " differs from its raw mirror after iteration "
                      << it;
        return -1;
      }
    }
  }
  return envs.TotalCounters().episodes;
}

TEST(RawPhysicsLoop, MirrorsEveryEnvAcrossTerminations) {
  // Hopper under random actions falls (terminates) within tens of steps.
  EXPECT_GT(RunMirrored("hopper", 6, 2, 300), 6);
}

TEST(RawPhysicsLoop, MirrorsTheActionScale) {
  // Humanoid's actions are scaled onto ±0.4; it falls (terminates) quickly too.
  EXPECT_GT(RunMirrored("humanoid", 3, 2, 150), 3);
}

TEST(RawPhysicsLoop, MirrorsEveryEnvAcrossTimeLimits) {
  // dm_control episodes end only at the 1000-step limit. Cartpole integrates with RK4 (whole
  // mj_step substeps), reacher with Euler (a first mj_step2 substep).
  EXPECT_EQ(RunMirrored("cartpole-swingup", 4, 2, 1001), 4);
  EXPECT_EQ(RunMirrored("reacher-hard", 3, 2, 1001), 3);
}

TEST(RawPhysicsLoop, MirrorsTheTasksOwnActionMapping) {
  // Meta-World's action moves a mocap target and drives two gripper servos (act_dim 4, nu 2);
  // its episodes end at the 500-step limit.
  EXPECT_EQ(RunMirrored("metaworld-reach", 3, 2, 501), 3);
}

TEST(RawPhysicsLoop, RefusesAnAnalyticTask) {
  auto task = vecenv::MakeTask("pendulum");
  vecenv::VecEnv envs(task, {.num_envs = 1, .seed = 1});
  EXPECT_FALSE(RawPhysicsLoop::Supported(*task));
  try {
    RawPhysicsLoop raw(envs);
    FAIL() << "a raw loop over pendulum was built";
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
    EXPECT_NE(std::string(e.what()).find("pendulum is not simulated by MuJoCo"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace pbac::bench
