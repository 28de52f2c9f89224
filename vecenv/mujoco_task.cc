#include "vecenv/mujoco_task.h"

#include "core/error.h"

namespace pbac::vecenv {

MujocoTask::MujocoTask(TaskSpec spec, ModelPtr model) : Task(std::move(spec)), model_(std::move(model)) {
  PBAC_CHECK(model_ != nullptr, "task {} has no model", this->spec().id);
  PBAC_CHECK(this->spec().act_dim == model_->nu, "task {}: act_dim {} but model nu {}",
             this->spec().id, this->spec().act_dim, model_->nu);
}

std::unique_ptr<EnvInstance> MujocoTask::MakeInstance() const {
  return std::make_unique<MujocoEnvInstance>(*this);
}

bool MujocoTask::AdvancePhysics(mjData* d) const noexcept {
  const mjModel* m = model_.get();
  for (int i = 0; i < spec().frame_skip; ++i) {
    mj_step(m, d);
    if (PhysicsFaultWarnings(*d) != 0) [[unlikely]] return false;
  }
  switch (spec().post_step) {
    case PostStep::kNone: break;
    case PostStep::kRnePostConstraint: mj_rnePostConstraint(m, d); break;
    case PostStep::kStep1: mj_step1(m, d); break;
  }
  return true;
}

MujocoEnvInstance::MujocoEnvInstance(const MujocoTask& task)
    : task_(task), data_(MakeData(task.model())) {}

void MujocoEnvInstance::Reset(core::RngStream& rng, float* obs) noexcept {
  task_.Reset(data_.get(), rng, obs);
}

StepOutcome MujocoEnvInstance::Step(const float* action, float* obs) noexcept {
  mjData* d = data_.get();
  const double scale = task_.spec().action_scale;
  for (int i = 0; i < task_.spec().act_dim; ++i) d->ctrl[i] = scale * action[i];
  const PreStep pre = task_.BeforeStep(d);
  if (!task_.AdvancePhysics(d)) return StepOutcome::PhysicsFault();
  return task_.AfterStep(d, pre, action, obs);
}

void RequireModelDims(const mjModel& m, std::string_view what, int nq, int nv, int nu) {
  if (m.nq != nq || m.nv != nv || m.nu != nu) {
    core::Fail(core::ErrorKind::kInputData,
               "{} does not fit the task: expected nq={} nv={} nu={}, found nq={} nv={} nu={}", what,
               nq, nv, nu, m.nq, m.nv, m.nu);
  }
}

}  // namespace pbac::vecenv
