// The raw physics loop a VecEnv step is measured against: one spare mjData per env that mirrors
// the VecEnv's env, stepped with the task's own action mapping (MujocoTask::ApplyAction on the
// action clipped to [-1, 1]; for most tasks ctrl = action_scale x that action) and exactly
// MujocoTask::AdvancePhysics (mj_step x frame_skip, then the PostStep call), split over the
// same pool with the VecEnv's chunking. No observation, reward,
// autoreset or checks: 1.0 / ratio is what the engine adds on top of MuJoCo.
// Used by pbac_micro_bench and `pbac-bench env`.
//
//   bench::RawPhysicsLoop raw(envs);     // envs: a VecEnv of a MujocoTask, Reset already
//   loop {
//     envs.Step(pool, actions, out);     // timed, and, in either order,
//     raw.Step(pool, actions.data);      // timed: the same states, the same actions
//     raw.FollowEpisodeEnds(out);        // untimed
//   }
//
// Mirroring: both step bit-identical states from bit-identical controls, so they stay equal
// until the VecEnv ends an episode and resets that env; FollowEpisodeEnds then copies the new
// state of just those envs. Copying every env's state each iteration instead would have the
// caller's thread read every env's state, pulling those cache lines across cores before the
// measured step (it made the 2-thread VecEnv step of the cheapest tasks 3-5 % slower, an
// artefact that training, which never reads the state, does not have).
#pragma once

#include <vector>

#include "core/parallel.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/vec_env.h"

namespace pbac::bench {

class RawPhysicsLoop {
 public:
  // Copies every env's state. Throws core::Error(kUsage) if the task is not simulated by MuJoCo
  // (e.g. pendulum).
  explicit RawPhysicsLoop(vecenv::VecEnv& envs);
  // True when the task has a MuJoCo model (a raw loop exists).
  static bool Supported(const vecenv::Task& task);
  // One raw physics step of every env with these actions (num_envs x act_dim, row-major).
  void Step(core::ThreadPool& pool, const float* actions);
  // After a VecEnv step with the same actions: re-copies the state of the envs whose episode
  // ended in it (terminated or truncated: the VecEnv reset them).
  void FollowEpisodeEnds(const vecenv::StepOutput& out);
  // Env i's spare data, for tests.
  const mjData& data(int i) const { return *raw_[i]; }

 private:
  // The state mj_step starts from (time, qpos, qvel, act, ctrl, warm start), and its position and
  // velocity stages (mj_forward) where the first substep is mj_step2 (only there: the forward
  // is not a no-op on every model's state); the warning counters restart as after the VecEnv's
  // reset. mj_copyData would copy the whole arena.
  void CopyState(int i);

  vecenv::VecEnv& envs_;
  const vecenv::MujocoTask& task_;
  int act_dim_;
  std::vector<vecenv::DataPtr> raw_;
};

}  // namespace pbac::bench
