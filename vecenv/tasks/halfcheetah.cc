// HalfCheetah-v5 (Gymnasium) and the paper's sparse variant.
// ../shared/spec/environments.md §1.1, §4, §7. Registry ids: halfcheetah, halfcheetah-sparse (the
// paper gives no delay for HalfCheetah, so there is no very-sparse id; TaskOptions.delay still
// sets one). HalfCheetah has no healthy term and never terminates.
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
constexpr double kResetPosNoise = 0.1;  // qpos0 + U(±0.1) on all 9
constexpr double kResetVelNoise = 0.1;  // qvel = 0.1·N(0, 1) on all 9

}  // namespace

std::shared_ptr<const Task> MakeHalfCheetah(const TaskRequest& request) {
  const LocomotionReward reward = LocomotionReward::Resolve(
      request, {.default_ctrl_cost_weight = 0.1, .healthy_reward = 0.0});
  ModelPtr model = LoadTaskModel(request);
  RequireModelDims(*model, TaskModelName(request), kNq, kNv, kActDim);
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = reward.Describe(),
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = 1.0,
                .frame_skip = 5,
                .timestep = model->opt.timestep,
                .max_episode_steps = 1000,
                .post_step = PostStep::kNone,
                .coverage = QposCoverage("torso x (m)", -10, 90, "torso height (m, from its start)",
                                         -1, 1)};
  // Observation [qpos[1:9], qvel[0:9]], velocities not clipped; healthy_reward is 0 (no alive
  // bonus), and the episode never terminates (§4.5).
  return std::make_shared<PlanarLocomotionTask>(
      std::move(spec), std::move(model), reward,
      PlanarLocomotion{.reset_pos_noise = kResetPosNoise,
                       .reset_vel_kind = VelocityNoise::kNormal,
                       .reset_vel_noise = kResetVelNoise});
}

}  // namespace pbac::vecenv
