// Hopper-v5 (Gymnasium) and the paper's sparse / very-sparse variants.
// ../shared/spec/environments.md §1.1, §2, §7. Registry ids: hopper, hopper-sparse,
// hopper-verysparse.
#include <algorithm>
#include <cmath>

#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"

namespace pbac::vecenv {
namespace models {
extern const unsigned char hopper_xml[];
extern const std::size_t hopper_xml_size;
}  // namespace models

namespace {

constexpr int kObsDim = 11;
constexpr int kActDim = 3;
constexpr double kResetNoise = 5e-3;        // U(±0.005) on qpos and qvel
constexpr double kVelocityClip = 10.0;      // observation clips qvel to ±10
constexpr double kHealthyStateBound = 100;  // |qpos[2:], qvel| < 100 (strict)
constexpr double kHealthyMinZ = 0.7;        // z > 0.7 (strict)
constexpr double kHealthyAngle = 0.2;       // |angle| < 0.2 (strict)

class Hopper final : public MujocoTask {
 public:
  Hopper(TaskSpec spec, ModelPtr model, LocomotionReward reward)
      : MujocoTask(std::move(spec), std::move(model)), reward_(reward) {}

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    ResetAroundInitialState(m, d, rng, kResetNoise, VelocityNoise::kUniform, kResetNoise);
    mj_forward(&m, d);
    Observe(d, obs);
  }

  PreStep BeforeStep(const mjData* d) const noexcept override { return {d->qpos[0]}; }

  StepOutcome AfterStep(const mjData* d, const PreStep& pre, const float* action,
                        float* obs) const noexcept override {
    Observe(d, obs);
    const bool healthy = IsHealthy(d);
    const double reward = reward_.Reward(healthy, pre.x, d->qpos[0], spec().dt(), d->qpos[0],
                                         d->qvel[0], action, kActDim);
    return {reward, !healthy, false};
  }

 private:
  // [qpos[1:6], clip(qvel[0:6], ±10)]
  static void Observe(const mjData* d, float* obs) {
    for (int i = 0; i < 5; ++i) obs[i] = static_cast<float>(d->qpos[i + 1]);
    for (int i = 0; i < 6; ++i) {
      obs[5 + i] = static_cast<float>(std::clamp(d->qvel[i], -kVelocityClip, kVelocityClip));
    }
  }

  static bool IsHealthy(const mjData* d) {
    for (int i = 2; i < 6; ++i) {
      if (!(std::abs(d->qpos[i]) < kHealthyStateBound)) return false;
    }
    for (int i = 0; i < 6; ++i) {
      if (!(std::abs(d->qvel[i]) < kHealthyStateBound)) return false;
    }
    return d->qpos[1] > kHealthyMinZ && std::abs(d->qpos[2]) < kHealthyAngle;
  }

  LocomotionReward reward_;
};

}  // namespace

std::shared_ptr<const Task> MakeHopper(const TaskRequest& request) {
  const LocomotionReward reward = LocomotionReward::Resolve(
      request, {.default_ctrl_cost_weight = 1e-3, .verysparse_delay = 1.0});
  ModelPtr model = LoadTaskModel(request,
      "hopper.xml", {reinterpret_cast<const char*>(models::hopper_xml), models::hopper_xml_size});
  RequireModelDims(*model, TaskModelName(request, "hopper.xml"), 6, 6, 3);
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
  return std::make_shared<Hopper>(std::move(spec), std::move(model), reward);
}

}  // namespace pbac::vecenv
