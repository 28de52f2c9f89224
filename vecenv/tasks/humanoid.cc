// Humanoid-v5 (Gymnasium) and the paper's sparse / very-sparse variants.
// ../shared/spec/environments.md §1.1, §6, §7, §13.2.1. Registry ids: humanoid, humanoid-sparse
// (c = 0), humanoid-verysparse (c = 1). The agent acts in [-1, 1]; ctrl = 0.4·action (the
// actuators' ±0.4 range, Gymnasium's RescaleAction). The dense control cost is charged on ctrl
// (Gymnasium's own term); the position-delay variants charge it on the agent's action (the
// authors' wrapper sits outside RescaleAction, §7.1) and drop the contact cost (project decision).
// Both control-cost weights default to Humanoid's own 0.1.
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"

namespace pbac::vecenv {
namespace {

constexpr int kNq = 24;
constexpr int kNv = 23;
constexpr int kActDim = 17;
constexpr int kNbody = 14;  // world + 13 robot bodies
constexpr int kObsQpos = kNq - 2;                 // 22
constexpr int kObsCinert = 10 * (kNbody - 1);     // 130
constexpr int kObsCvel = 6 * (kNbody - 1);        // 78
constexpr int kObsActuator = kNv - 6;             // 17
constexpr int kObsContact = 6 * (kNbody - 1);     // 78
constexpr int kObsDim = kObsQpos + kNv + kObsCinert + kObsCvel + kObsActuator + kObsContact;
static_assert(kObsDim == 348);
constexpr double kActionScale = 0.4;
constexpr double kResetNoise = 0.01;          // qpos U(±0.01) on all 24, qvel U(±0.01) on all 23
constexpr double kContactCostWeight = 5e-7;
constexpr double kContactCostMax = 10.0;
constexpr double kHealthyMinZ = 1.0;          // z ∈ (1.0, 2.0) (strict)
constexpr double kHealthyMaxZ = 2.0;

class Humanoid final : public MujocoTask {
 public:
  Humanoid(TaskSpec spec, ModelPtr model, LocomotionReward reward)
      : MujocoTask(std::move(spec), std::move(model)), reward_(reward) {}

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    ResetAroundInitialState(m, d, rng, kResetNoise, VelocityNoise::kUniform, kResetNoise);
    // MuJoCo 2.2.2's mj_kinematics normalises the free-joint quaternion in qpos; Gymnasium on
    // MuJoCo >= 3.2 observes it as sampled (§13.2.1), so the reset observation keeps the sample.
    double quat[4];
    std::copy(d->qpos + 3, d->qpos + 7, quat);
    mj_forward(&m, d);  // no mj_rnePostConstraint: cfrc_ext is 0 (and ctrl 0 -> qfrc_actuator 0)
    Observe(d, obs);
    for (int i = 0; i < 4; ++i) obs[1 + i] = static_cast<float>(quat[i]);
  }

  // Mass-weighted CoM x as mjData holds it (RK4 last-stage kinematics after a step, §1.1).
  PreStep BeforeStep(const mjData* d) const noexcept override { return {CenterOfMassX(d)}; }

  StepOutcome AfterStep(const mjData* d, const PreStep& pre, const float* action,
                        float* obs) const noexcept override {
    Observe(d, obs);
    const bool healthy = IsHealthy(d);
    double reward;
    if (reward_.position_delay) {
      reward = reward_.Reward(healthy, pre.x, 0.0, spec().dt(), d->qpos[0], d->qvel[0], action,
                              kActDim);
    } else {
      double ctrl_sq = 0.0;
      for (int i = 0; i < kActDim; ++i) ctrl_sq += d->ctrl[i] * d->ctrl[i];
      reward = reward_.Reward(healthy, pre.x, CenterOfMassX(d), spec().dt(), d->qpos[0],
                              d->qvel[0], action, 0) -
               reward_.ctrl_cost_weight * ctrl_sq - ContactCost(d);
    }
    return {reward, !healthy, false};
  }

 private:
  double CenterOfMassX(const mjData* d) const {
    const mjModel& m = model();
    double mass = 0.0, x = 0.0;
    for (int b = 0; b < kNbody; ++b) {
      mass += m.body_mass[b];
      x += m.body_mass[b] * d->xipos[3 * b];
    }
    return x / mass;
  }

  // min(5e-7·Σ cfrc_ext², 10) over all 14 x 6 entries (the world row is 0).
  static double ContactCost(const mjData* d) {
    double sum = 0.0;
    for (int i = 0; i < 6 * kNbody; ++i) sum += d->cfrc_ext[i] * d->cfrc_ext[i];
    return std::min(kContactCostWeight * sum, kContactCostMax);
  }

  // [qpos[2:24], qvel, cinert[1:14], cvel[1:14], qfrc_actuator[6:23], cfrc_ext[1:14]], unclipped.
  static void Observe(const mjData* d, float* obs) {
    float* o = obs;
    for (int i = 2; i < kNq; ++i) *o++ = static_cast<float>(d->qpos[i]);
    for (int i = 0; i < kNv; ++i) *o++ = static_cast<float>(d->qvel[i]);
    for (int i = 0; i < kObsCinert; ++i) *o++ = static_cast<float>(d->cinert[10 + i]);
    for (int i = 0; i < kObsCvel; ++i) *o++ = static_cast<float>(d->cvel[6 + i]);
    for (int i = 6; i < kNv; ++i) *o++ = static_cast<float>(d->qfrc_actuator[i]);
    for (int i = 0; i < kObsContact; ++i) *o++ = static_cast<float>(d->cfrc_ext[6 + i]);
  }

  static bool IsHealthy(const mjData* d) {
    const double z = d->qpos[2];
    return z > kHealthyMinZ && z < kHealthyMaxZ;  // false for NaN
  }

  LocomotionReward reward_;
};

}  // namespace

std::shared_ptr<const Task> MakeHumanoid(const TaskRequest& request) {
  const LocomotionReward reward = LocomotionReward::Resolve(
      request, {.default_ctrl_cost_weight = 0.1,
                .verysparse_delay = 1.0,
                .healthy_reward = 5.0,
                .forward_weight = 1.25});
  ModelPtr model = LoadTaskModel(request);
  RequireModelDims(*model, TaskModelName(request), kNq, kNv, kActDim);
  if (model->nbody != kNbody) {
    core::Fail(core::ErrorKind::kInputData, "{} does not fit the task: it has {} bodies, the observation assumes {}",
               TaskModelName(request),
             model->nbody, kNbody);
  }
  std::string variant = reward.Describe();
  if (!reward.position_delay) variant += " on-ctrl contact=5e-07 cap=10";
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = std::move(variant),
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = kActionScale,
                .frame_skip = 5,
                .timestep = model->opt.timestep,
                .max_episode_steps = 1000,
                .post_step = PostStep::kRnePostConstraint,
                .coverage = QposCoverage("torso x (m)", -10, 10, "torso y (m)", -10, 10)};
  return std::make_shared<Humanoid>(std::move(spec), std::move(model), reward);
}

}  // namespace pbac::vecenv
