#include "vecenv/tasks/planar_locomotion.h"

#include <algorithm>

#include "core/error.h"

namespace pbac::vecenv {

PlanarLocomotionTask::PlanarLocomotionTask(TaskSpec spec, ModelPtr model, LocomotionReward reward,
                                           PlanarLocomotion shape)
    : MujocoTask(std::move(spec), std::move(model)), reward_(reward), shape_(shape) {
  const mjModel& m = this->model();
  PBAC_CHECK(this->spec().obs_dim == m.nq - 1 + m.nv, "a planar task observes qpos[1:] and qvel");
}

void PlanarLocomotionTask::Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept {
  const mjModel& m = model();
  ResetAroundInitialState(m, d, rng, shape_.reset_pos_noise, shape_.reset_vel_kind,
                          shape_.reset_vel_noise);
  mj_forward(&m, d);
  Observe(d, obs);
}

StepOutcome PlanarLocomotionTask::AfterStep(const mjData* d, const PreStep& pre,
                                            const float* action, float* obs) const noexcept {
  Observe(d, obs);
  const bool healthy = shape_.healthy == nullptr || shape_.healthy(d);
  const double reward = reward_.Reward(healthy, pre.x, d->qpos[0], spec().dt(), d->qpos[0],
                                       d->qvel[0], action, spec().act_dim);
  return {reward, !healthy, false};
}

void PlanarLocomotionTask::Observe(const mjData* d, float* obs) const {
  const mjModel& m = model();
  for (int i = 0; i < m.nq - 1; ++i) obs[i] = static_cast<float>(d->qpos[i + 1]);
  for (int i = 0; i < m.nv; ++i) {
    const double v = shape_.velocity_clip
                         ? std::clamp(d->qvel[i], -*shape_.velocity_clip, *shape_.velocity_clip)
                         : d->qvel[i];
    obs[m.nq - 1 + i] = static_cast<float>(v);
  }
}

}  // namespace pbac::vecenv
