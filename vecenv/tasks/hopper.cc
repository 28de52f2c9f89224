// Hopper-v5 (Gymnasium) and the paper's sparse / very-sparse variants.
// ../shared/spec/environments.md §1.1, §2, §7. Registry ids: hopper, hopper-sparse,
// hopper-verysparse.
#include <cmath>

#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"
#include "vecenv/tasks/planar_locomotion.h"

namespace pbac::vecenv {
namespace {

constexpr int kObsDim = 11;
constexpr int kActDim = 3;
constexpr double kResetNoise = 5e-3;        // U(±0.005) on qpos and qvel
constexpr double kVelocityClip = 10.0;      // observation clips qvel to ±10
constexpr double kHealthyStateBound = 100;  // |qpos[2:], qvel| < 100 (strict)
constexpr double kHealthyMinZ = 0.7;        // z > 0.7 (strict)
constexpr double kHealthyAngle = 0.2;       // |angle| < 0.2 (strict)

// |qpos[2:], qvel| < 100, z > 0.7 and |angle| < 0.2, all strict (NaN fails them).
bool IsHealthy(const mjData* d) {
  for (int i = 2; i < 6; ++i) {
    if (!(std::abs(d->qpos[i]) < kHealthyStateBound)) return false;
  }
  for (int i = 0; i < 6; ++i) {
    if (!(std::abs(d->qvel[i]) < kHealthyStateBound)) return false;
  }
  return d->qpos[1] > kHealthyMinZ && std::abs(d->qpos[2]) < kHealthyAngle;
}

}  // namespace

std::shared_ptr<const Task> MakeHopper(const TaskRequest& request) {
  const LocomotionReward reward = LocomotionReward::Resolve(
      request, {.default_ctrl_cost_weight = 1e-3, .verysparse_delay = 1.0});
  ModelPtr model = LoadTaskModel(request);
  RequireModelDims(*model, TaskModelName(request), 6, 6, 3);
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
  // Observation [qpos[1:6], clip(qvel[0:6], ±10)].
  return std::make_shared<PlanarLocomotionTask>(
      std::move(spec), std::move(model), reward,
      PlanarLocomotion{.reset_pos_noise = kResetNoise,
                       .reset_vel_kind = VelocityNoise::kUniform,
                       .reset_vel_noise = kResetNoise,
                       .velocity_clip = kVelocityClip,
                       .healthy = IsHealthy});
}

}  // namespace pbac::vecenv
