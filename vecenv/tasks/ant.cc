// Ant-v5 (Gymnasium) and the paper's sparse / very-sparse variants.
// ../shared/spec/environments.md §1.1, §5, §7, §13.2.1. Registry ids: ant, ant-sparse (c = 0),
// ant-verysparse (c = 2). The position-delay variants replace the whole reward, contact cost
// included (project decision); their control-cost weight defaults to Ant's own 0.5.
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"

namespace pbac::vecenv {
namespace {

constexpr int kNq = 15;
constexpr int kNv = 14;
constexpr int kActDim = 8;
constexpr int kNbody = 14;                      // world + 13 robot bodies
constexpr int kContactObs = 6 * (kNbody - 1);   // clip(cfrc_ext[1:14], ±1), 78
constexpr int kObsDim = (kNq - 2) + kNv + kContactObs;  // 13 + 14 + 78 = 105
constexpr int kTorso = 1;                       // body id of the torso
constexpr double kResetNoise = 0.1;             // qpos U(±0.1) on all 15, qvel 0.1·N(0, 1)
constexpr double kContactClip = 1.0;            // cfrc_ext elements clipped to ±1 (obs and cost)
constexpr double kContactCostWeight = 5e-4;
constexpr double kHealthyMinZ = 0.2;            // z ∈ [0.2, 1.0] (inclusive)
constexpr double kHealthyMaxZ = 1.0;

class Ant final : public MujocoTask {
 public:
  Ant(TaskSpec spec, ModelPtr model, LocomotionReward reward)
      : MujocoTask(std::move(spec), std::move(model)), reward_(reward) {}

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    ResetAroundInitialState(m, d, rng, kResetNoise, VelocityNoise::kNormal, kResetNoise);
    // MuJoCo 2.2.2's mj_kinematics normalises the free-joint quaternion in qpos; Gymnasium on
    // MuJoCo >= 3.2 observes it as sampled (§13.2.1), so the reset observation keeps the sample.
    double quat[4];
    std::copy(d->qpos + 3, d->qpos + 7, quat);
    mj_forward(&m, d);  // no mj_rnePostConstraint: the contact part of the observation is 0
    Observe(d, obs);
    for (int i = 0; i < 4; ++i) obs[1 + i] = static_cast<float>(quat[i]);
  }

  // Torso frame origin as mjData holds it (RK4 last-stage kinematics after a step, §1.1).
  PreStep BeforeStep(const mjData* d) const noexcept override { return {d->xpos[3 * kTorso]}; }

  StepOutcome AfterStep(const mjData* d, const PreStep& pre, const float* action,
                        float* obs) const noexcept override {
    Observe(d, obs);
    const bool healthy = IsHealthy(d);
    double reward = reward_.Reward(healthy, pre.x, d->xpos[3 * kTorso], spec().dt(), d->qpos[0],
                                   d->qvel[0], action, kActDim);
    if (!reward_.position_delay) reward -= kContactCostWeight * ContactSumOfSquares(d);
    return {reward, !healthy, false};
  }

 private:
  static double ClipContact(double f) { return std::clamp(f, -kContactClip, kContactClip); }

  // [qpos[2:15], qvel[0:14], clip(cfrc_ext[1:14], ±1)] (per body: torque xyz, force xyz)
  static void Observe(const mjData* d, float* obs) {
    for (int i = 0; i < kNq - 2; ++i) obs[i] = static_cast<float>(d->qpos[i + 2]);
    for (int i = 0; i < kNv; ++i) obs[kNq - 2 + i] = static_cast<float>(d->qvel[i]);
    const double* f = d->cfrc_ext + 6;  // bodies 1..13
    for (int i = 0; i < kContactObs; ++i) {
      obs[kNq - 2 + kNv + i] = static_cast<float>(ClipContact(f[i]));
    }
  }

  // Σ clip(cfrc_ext, ±1)² over all 14 x 6 entries (the world row is 0).
  static double ContactSumOfSquares(const mjData* d) {
    double sum = 0.0;
    for (int i = 0; i < 6 * kNbody; ++i) {
      const double c = ClipContact(d->cfrc_ext[i]);
      sum += c * c;
    }
    return sum;
  }

  static bool IsHealthy(const mjData* d) {
    for (int i = 0; i < kNq; ++i) {
      if (!std::isfinite(d->qpos[i])) return false;
    }
    for (int i = 0; i < kNv; ++i) {
      if (!std::isfinite(d->qvel[i])) return false;
    }
    const double z = d->qpos[2];
    return z >= kHealthyMinZ && z <= kHealthyMaxZ;
  }

  LocomotionReward reward_;
};

}  // namespace

std::shared_ptr<const Task> MakeAnt(const TaskRequest& request) {
  const LocomotionReward reward = LocomotionReward::Resolve(
      request, {.default_ctrl_cost_weight = 0.5, .verysparse_delay = 2.0});
  ModelPtr model = LoadTaskModel(request);
  RequireModelDims(*model, TaskModelName(request), kNq, kNv, kActDim);
  if (model->nbody != kNbody) {
    core::Fail(core::ErrorKind::kInputData, "{} does not fit the task: it has {} bodies, the cfrc_ext slices assume {}",
               TaskModelName(request),
             model->nbody, kNbody);
  }
  std::string variant = reward.Describe();
  if (!reward.position_delay) variant += " contact=0.0005";
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = std::move(variant),
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = 1.0,
                .frame_skip = 5,
                .timestep = model->opt.timestep,
                .max_episode_steps = 1000,
                .post_step = PostStep::kRnePostConstraint,
                .coverage = QposCoverage("torso x (m)", -10, 10, "torso y (m)", -10, 10)};
  return std::make_shared<Ant>(std::move(spec), std::move(model), reward);
}

}  // namespace pbac::vecenv
