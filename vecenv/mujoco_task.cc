#include "vecenv/mujoco_task.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <string>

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

namespace {

std::string FoldLines(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

const char* ObjectTypeName(mjtObj type) {
  switch (type) {
    case mjOBJ_BODY: return "body";
    case mjOBJ_GEOM: return "geom";
    case mjOBJ_SITE: return "site";
    case mjOBJ_JOINT: return "joint";
    case mjOBJ_ACTUATOR: return "actuator";
    default: return "object";
  }
}

ModelPtr LoadModelFile(const std::string& path) {
  InstallMujocoHandlers();
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    core::Fail(core::ErrorKind::kInputData, "cannot load model {}: {}", path,
               std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) {
    core::Fail(core::ErrorKind::kInputData, "cannot load model {}: it is a directory", path);
  }
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    std::fclose(f);
  } else {
    core::Fail(core::ErrorKind::kInputData, "cannot read model {}: {}", path,
               std::strerror(errno));
  }
  if (st.st_size == 0) {
    core::Fail(core::ErrorKind::kInputData, "cannot compile model {}: the file is empty", path);
  }
  char error[1024] = {};
  mjModel* model = mj_loadXML(path.c_str(), nullptr, error, sizeof(error));
  if (model == nullptr) {
    core::Fail(core::ErrorKind::kInputData, "cannot compile model {}: {}", path,
               FoldLines(error));
  }
  ModelPtr result(model, MjModelDeleter{});
  for (int i = 0; i < model->nu; ++i) {
    const char* name = mj_id2name(model, mjOBJ_ACTUATOR, i);
    const double lo = model->actuator_ctrlrange[2 * i], hi = model->actuator_ctrlrange[2 * i + 1];
    if (!model->actuator_ctrllimited[i] || !std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi)) {
      core::Fail(core::ErrorKind::kInputData,
                 "model {}: actuator {} ('{}') has no finite control range (set ctrllimited=\"true\" "
                 "and ctrlrange)",
                 path, i, name != nullptr ? name : "");
    }
  }
  return result;
}

}  // namespace

ModelPtr LoadTaskModel(const TaskRequest& request, std::string_view builtin_file_name,
                       std::string_view builtin_xml) {
  if (!request.options.model_file) return CompileModel(builtin_file_name, builtin_xml);
  return LoadModelFile(*request.options.model_file);
}

std::string TaskModelName(const TaskRequest& request, std::string_view builtin_file_name) {
  return request.options.model_file ? *request.options.model_file : std::string(builtin_file_name);
}

int RequireModelObject(const mjModel& m, std::string_view what, mjtObj type, const char* name) {
  const int id = mj_name2id(&m, type, name);
  if (id < 0) {
    core::Fail(core::ErrorKind::kInputData, "model {} does not fit the task: it has no {} named '{}'",
               what, ObjectTypeName(type), name);
  }
  return id;
}

}  // namespace pbac::vecenv
