// dm_control cartpole: swingup (smooth reward) and swingup_sparse.
// ../shared/spec/environments.md §1.2, §8, §9. Registry ids: cartpole-swingup,
// cartpole-swingup_sparse.
#include <cmath>
#include <numbers>

#include "core/error.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"

namespace pbac::vecenv {
namespace {

constexpr int kObsDim = 5;
constexpr int kActDim = 1;
constexpr int kPoleBody = 2;
constexpr double kResetNoise = 0.01;  // 0.01·N(0, 1) on slider, hinge offset and both velocities

class Cartpole final : public MujocoTask {
 public:
  Cartpole(TaskSpec spec, ModelPtr model, bool sparse)
      : MujocoTask(std::move(spec), std::move(model)), sparse_(sparse) {}

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    mj_resetData(&m, d);
    d->qpos[0] = kResetNoise * rng.Normal();
    d->qpos[1] = std::numbers::pi + kResetNoise * rng.Normal();
    d->qvel[0] = kResetNoise * rng.Normal();
    d->qvel[1] = kResetNoise * rng.Normal();
    mj_forward(&m, d);
    Observe(d, obs);
  }

  StepOutcome AfterStep(const mjData* d, const PreStep& /*pre*/, const float* /*action*/,
                        float* obs) const noexcept override {
    Observe(d, obs);
    const double x = d->qpos[0];
    const double cos_pole = PoleCos(d);
    if (sparse_) {
      return {Tolerance(x, -0.25, 0.25) * Tolerance(cos_pole, 0.995, 1.0), false, false};
    }
    const double upright = (cos_pole + 1.0) / 2.0;
    const double centered = (1.0 + Tolerance(x, 0.0, 0.0, 2.0)) / 2.0;
    const double small_control =
        (4.0 + Tolerance(d->ctrl[0], 0.0, 0.0, 1.0, Sigmoid::kQuadratic, 0.0)) / 5.0;
    const double small_velocity = (1.0 + Tolerance(d->qvel[1], 0.0, 0.0, 5.0)) / 2.0;
    return {upright * small_control * small_velocity * centered, false, false};
  }

 private:
  // Pole body's world rotation (row-major 3x3): zz = cos θ, xz = sin θ.
  static double PoleCos(const mjData* d) { return d->xmat[9 * kPoleBody + 8]; }
  static double PoleSin(const mjData* d) { return d->xmat[9 * kPoleBody + 2]; }

  // [cart x, cos θ, sin θ, ẋ, θ̇]
  static void Observe(const mjData* d, float* obs) {
    obs[0] = static_cast<float>(d->qpos[0]);
    obs[1] = static_cast<float>(PoleCos(d));
    obs[2] = static_cast<float>(PoleSin(d));
    obs[3] = static_cast<float>(d->qvel[0]);
    obs[4] = static_cast<float>(d->qvel[1]);
  }

  bool sparse_;
};

}  // namespace

std::shared_ptr<const Task> MakeCartpole(const TaskRequest& request) {
  RequireNoTaskOptions(request);
  const bool sparse = request.variant == "swingup_sparse";
  ModelPtr model = LoadTaskModel(request);
  const std::string name = TaskModelName(request);
  RequireModelDims(*model, name, 2, 2, 1);
  if (RequireModelObject(*model, name, mjOBJ_BODY, "pole_1") != kPoleBody) {
    core::Fail(core::ErrorKind::kInputData, "{} does not fit the task: body pole_1 must be body {}",
               name, kPoleBody);
  }
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = sparse ? "dmc swingup_sparse (0/1)" : "dmc swingup (smooth, [0,1])",
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = 1.0,
                .frame_skip = 1,
                .timestep = model->opt.timestep,
                .max_episode_steps = 1000,
                .post_step = PostStep::kStep1,
                .coverage = {.x = {.label = "cart position (m)",
                                    .source = CoverageAxis::Source::kQpos, .index = 0,
                                    .component = 0, .min = -1.8, .max = 1.8},
                             .y = {.label = "pole angle from upright (rad)",
                                    .source = CoverageAxis::Source::kQposAngle, .index = 1,
                                    .component = 0, .offset = 0.0, .min = -std::numbers::pi,
                                    .max = std::numbers::pi}}};
  return std::make_shared<Cartpole>(std::move(spec), std::move(model), sparse);
}

}  // namespace pbac::vecenv
