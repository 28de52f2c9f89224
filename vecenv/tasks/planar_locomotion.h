// What Gymnasium's planar runners share (Hopper, Walker2d, HalfCheetah; environments.md §2-§4):
// the torso's x is qpos[0], the observation is [qpos[1:], qvel] with the velocities optionally
// clipped, the reward is LocomotionReward on the torso's x displacement over the step, and the
// episode ends when the task's health test fails (or never). Each task file keeps its constants,
// its health test and its spec.
#pragma once

#include <optional>

#include "vecenv/mujoco_task.h"
#include "vecenv/reward_terms.h"

namespace pbac::vecenv {

struct PlanarLocomotion {
  double reset_pos_noise = 0;  // qpos = qpos0 + U(±reset_pos_noise)
  VelocityNoise reset_vel_kind = VelocityNoise::kUniform;
  double reset_vel_noise = 0;  // qvel = U(±noise) or noise · N(0, 1)
  std::optional<double> velocity_clip;  // observed qvel clipped to ±clip; none: as is
  // The health test after a step; the episode terminates when it fails. nullptr: always healthy
  // (the episode only truncates).
  bool (*healthy)(const mjData* d) = nullptr;
};

// The spec's obs_dim must be nq - 1 + nv.
class PlanarLocomotionTask final : public MujocoTask {
 public:
  PlanarLocomotionTask(TaskSpec spec, ModelPtr model, LocomotionReward reward,
                       PlanarLocomotion shape);

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override;
  PreStep BeforeStep(const mjData* d) const noexcept override { return {d->qpos[0]}; }
  StepOutcome AfterStep(const mjData* d, const PreStep& pre, const float* action,
                        float* obs) const noexcept override;

 private:
  void Observe(const mjData* d, float* obs) const;

  LocomotionReward reward_;
  PlanarLocomotion shape_;
};

}  // namespace pbac::vecenv
