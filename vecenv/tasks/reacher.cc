// dm_control reacher: easy (target radius 0.05) and hard (0.015).
// ../shared/spec/environments.md §1.2, §8, §11, §14. Registry ids: reacher-easy, reacher-hard.
//
// dm_control moves and resizes the world geom "target" in the model every episode. The mjModel
// here is shared read-only by every env, so each env keeps its target in its own mjData instead:
// userdata[0], userdata[1] = target (x, y), userdata[2] = target radius (the model reserves them
// with <size nuserdata="3">). The target is a world geom with contacts disabled, so it has no
// physical effect; the observation and reward read it from there instead of geom_xpos.
#include <cmath>
#include <numbers>

#include "core/error.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"

namespace pbac::vecenv {
namespace {

constexpr int kObsDim = 6;
constexpr int kActDim = 2;
constexpr double kBigTarget = 0.05;     // easy
constexpr double kSmallTarget = 0.015;  // hard
constexpr double kTargetMinRadius = 0.05, kTargetMaxRadius = 0.20;  // polar distance from origin

class Reacher final : public MujocoTask {
 public:
  Reacher(TaskSpec spec, ModelPtr model, double target_size)
      : MujocoTask(std::move(spec), std::move(model)), target_size_(target_size) {
    const mjModel& m = this->model();
    finger_geom_ = mj_name2id(&m, mjOBJ_GEOM, "finger");
    wrist_joint_ = mj_name2id(&m, mjOBJ_JOINT, "wrist");
    PBAC_CHECK(finger_geom_ >= 0 && wrist_joint_ >= 0 && m.nuserdata >= 3,
               "reacher.xml lacks the finger geom, the wrist joint or nuserdata >= 3");
    finger_size_ = m.geom_size[3 * finger_geom_];
  }

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    mj_resetData(&m, d);
    // randomize_limited_and_rotational_joints: unlimited hinge U(−π, π), limited hinge U(range).
    d->qpos[0] = rng.Uniform(-std::numbers::pi, std::numbers::pi);
    d->qpos[1] = rng.Uniform(m.jnt_range[2 * wrist_joint_], m.jnt_range[2 * wrist_joint_ + 1]);
    const double angle = rng.Uniform(0.0, 2.0 * std::numbers::pi);
    const double radius = rng.Uniform(kTargetMinRadius, kTargetMaxRadius);
    d->userdata[0] = radius * std::sin(angle);
    d->userdata[1] = radius * std::cos(angle);
    d->userdata[2] = target_size_;
    mj_forward(&m, d);
    Observe(d, obs);
  }

  StepOutcome AfterStep(const mjData* d, const PreStep& /*pre*/, const float* /*action*/,
                        float* obs) const noexcept override {
    Observe(d, obs);
    const double dx = d->userdata[0] - FingerX(d), dy = d->userdata[1] - FingerY(d);
    const double radii = d->userdata[2] + finger_size_;
    // dm_control's np.linalg.norm: sqrt of the dot product (std::hypot's overflow-safe scaling
    // cost 1 % of the env step and is not what the reference computes).
    return {Tolerance(std::sqrt(dx * dx + dy * dy), 0.0, radii), false, false};
  }

 private:
  double FingerX(const mjData* d) const { return d->geom_xpos[3 * finger_geom_]; }
  double FingerY(const mjData* d) const { return d->geom_xpos[3 * finger_geom_ + 1]; }

  // [shoulder, wrist, to_target x, to_target y, shoulder velocity, wrist velocity]
  void Observe(const mjData* d, float* obs) const {
    obs[0] = static_cast<float>(d->qpos[0]);
    obs[1] = static_cast<float>(d->qpos[1]);
    obs[2] = static_cast<float>(d->userdata[0] - FingerX(d));
    obs[3] = static_cast<float>(d->userdata[1] - FingerY(d));
    obs[4] = static_cast<float>(d->qvel[0]);
    obs[5] = static_cast<float>(d->qvel[1]);
  }

  double target_size_;
  double finger_size_ = 0.0;
  int finger_geom_ = -1;
  int wrist_joint_ = -1;
};

}  // namespace

std::shared_ptr<const Task> MakeReacher(const TaskRequest& request) {
  RequireNoTaskOptions(request);
  const bool hard = request.variant == "hard";
  ModelPtr model = LoadTaskModel(request);
  const std::string name = TaskModelName(request);
  RequireModelDims(*model, name, 2, 2, 2);
  const int finger = RequireModelObject(*model, name, mjOBJ_GEOM, "finger");
  RequireModelObject(*model, name, mjOBJ_JOINT, "wrist");
  if (model->nuserdata < 3) {
    core::Fail(core::ErrorKind::kInputData, "{} does not fit the task: nuserdata {} < 3", name,
               model->nuserdata);
  }
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = hard ? "dmc hard (0/1, target radius 0.015)"
                                       : "dmc easy (0/1, target radius 0.05)",
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = 1.0,
                .frame_skip = 1,
                .timestep = model->opt.timestep,
                .max_episode_steps = 1000,
                .post_step = PostStep::kStep1,
                .coverage = {.x = {.label = "fingertip x (m)",
                                    .source = CoverageAxis::Source::kGeomPos, .index = finger,
                                    .component = 0, .min = -0.3, .max = 0.3},
                             .y = {.label = "fingertip y (m)",
                                    .source = CoverageAxis::Source::kGeomPos, .index = finger,
                                    .component = 1, .min = -0.3, .max = 0.3}}};
  return std::make_shared<Reacher>(std::move(spec), std::move(model),
                                   hard ? kSmallTarget : kBigTarget);
}

}  // namespace pbac::vecenv
