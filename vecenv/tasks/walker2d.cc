// Walker2d-v5 (Gymnasium) and the paper's sparse variant.
// ../shared/spec/environments.md §1.1, §3, §7. Registry ids: walker2d, walker2d-sparse (the paper
// gives no delay for Walker2d, so there is no very-sparse id; TaskOptions.delay still sets one).
#include <cmath>

#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"
#include "vecenv/tasks/planar_locomotion.h"

namespace pbac::vecenv {
namespace {

constexpr int kObsDim = 17;
constexpr int kActDim = 6;
constexpr int kNq = 9;
constexpr int kNv = 9;
constexpr double kResetNoise = 5e-3;    // U(±0.005) on qpos and qvel
constexpr double kVelocityClip = 10.0;  // observation clips qvel to ±10
constexpr double kHealthyMinZ = 0.8;    // z ∈ (0.8, 2.0) (strict)
constexpr double kHealthyMaxZ = 2.0;
constexpr double kHealthyAngle = 1.0;   // angle ∈ (−1, 1) (strict)

// No state-range or finiteness test in v5 (§3.5); NaN fails the comparisons, so it is unhealthy.
bool IsHealthy(const mjData* d) {
  const double z = d->qpos[1], angle = d->qpos[2];
  return z > kHealthyMinZ && z < kHealthyMaxZ && angle > -kHealthyAngle && angle < kHealthyAngle;
}

}  // namespace

std::shared_ptr<const Task> MakeWalker2d(const TaskRequest& request) {
  const LocomotionReward reward =
      LocomotionReward::Resolve(request, {.default_ctrl_cost_weight = 1e-3});
  ModelPtr model = LoadTaskModel(request);
  RequireModelDims(*model, TaskModelName(request), kNq, kNv, kActDim);
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = reward.Describe(),
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = 1.0,
                .frame_skip = 4,
                .timestep = model->opt.timestep,
                .max_episode_steps = 1000,
                .post_step = PostStep::kNone,
                .coverage = QposCoverage("torso x (m)", -2, 18, "torso height (m)", 0, 2)};
  // Observation [qpos[1:9], clip(qvel[0:9], ±10)].
  return std::make_shared<PlanarLocomotionTask>(
      std::move(spec), std::move(model), reward,
      PlanarLocomotion{.reset_pos_noise = kResetNoise,
                       .reset_vel_kind = VelocityNoise::kUniform,
                       .reset_vel_noise = kResetNoise,
                       .velocity_clip = kVelocityClip,
                       .healthy = IsHealthy});
}

}  // namespace pbac::vecenv
