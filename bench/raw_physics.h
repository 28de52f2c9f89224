// The raw physics loop a VecEnv step is measured against: for every env, the state of the
// VecEnv's env copied into a spare mjData (untimed), then ctrl = action and exactly the task's
// MujocoTask::AdvancePhysics (mj_step x frame_skip, then the PostStep call), split over the same
// pool with the VecEnv's chunking. No observation, reward, autoreset or checks: 1.0 / ratio is
// what the engine adds on top of MuJoCo. Used by pbac_micro_bench and `pbac-bench env`.
//
//   bench::RawPhysicsLoop raw(envs);     // envs: a VecEnv of a MujocoTask, Reset already
//   raw.CopyStates();                    // untimed
//   raw.Step(pool, actions);             // num_envs x act_dim
#pragma once

#include <vector>

#include "core/parallel.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/vec_env.h"

namespace pbac::bench {

class RawPhysicsLoop {
 public:
  // Throws core::Error(kUsage) if the task is not simulated by MuJoCo (e.g. pendulum).
  explicit RawPhysicsLoop(vecenv::VecEnv& envs);
  // True when the task has a MuJoCo model (a raw loop exists).
  static bool Supported(const vecenv::Task& task);
  // Copies what mj_step's result depends on (time, qpos, qvel, act, warm start) from each of the
  // VecEnv's envs into the spare data (mj_copyData would copy the whole arena and evict every
  // cache between the two timed loops).
  void CopyStates();
  // One raw physics step of every env with these actions (num_envs x act_dim, row-major).
  void Step(core::ThreadPool& pool, const float* actions);

 private:
  vecenv::VecEnv& envs_;
  const vecenv::MujocoTask& task_;
  int act_dim_;
  std::vector<vecenv::DataPtr> raw_;
};

}  // namespace pbac::bench
