#include "vecenv/mujoco_task.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#include "core/error.h"
#include "vecenv/builtin_models.h"

namespace pbac::vecenv {

namespace {

// The mjData fields a checkpoint keeps, in order: the inputs of one mj_step (time, qpos, qvel,
// act, ctrl, qacc_warmstart, userdata, mocap_pos, mocap_quat), or the end state a rebuild is
// checked against (time, qpos, qvel, act, qacc_warmstart). The mocap fields come last and are
// empty for a model without mocap bodies, whose record therefore does not change with them.
enum class Fields { kStepInputs, kEndState };

template <typename Data, typename F>
void ForEachField(const mjModel& m, Data* d, Fields which, F&& f) {
  f(&d->time, 1);
  f(d->qpos, m.nq);
  f(d->qvel, m.nv);
  f(d->act, m.na);
  if (which == Fields::kStepInputs) f(d->ctrl, m.nu);
  f(d->qacc_warmstart, m.nv);
  if (which == Fields::kStepInputs) {
    f(d->userdata, m.nuserdata);
    f(d->mocap_pos, 3 * m.nmocap);
    f(d->mocap_quat, 4 * m.nmocap);
  }
}

// The number of values ForEachField visits.
int FieldsSize(const mjModel& m, Fields which) {
  return 1 + m.nq + 2 * m.nv + m.na +
         (which == Fields::kStepInputs ? m.nu + m.nuserdata + 7 * m.nmocap : 0);
}

void Gather(const mjModel& m, const mjData* d, Fields which, double* out) {
  ForEachField(m, d, which, [&](const mjtNum* field, int n) { out = std::copy_n(field, n, out); });
}

void Scatter(const mjModel& m, const double* in, Fields which, mjData* d) {
  ForEachField(m, d, which, [&](mjtNum* field, int n) {
    std::copy_n(in, n, field);
    in += n;
  });
}

// Where each step input after time lies in an mjData's buffer, in doubles: the same for every
// mjData of one model (mj_makeData lays the buffer out from the model's sizes alone).
std::vector<int> StepInputOffsets(const mjModel& m, const mjData& probe) {
  const auto* buffer = static_cast<const mjtNum*>(probe.buffer);
  std::vector<int> offsets;
  ForEachField(m, &probe, Fields::kStepInputs, [&](const mjtNum* field, int n) {
    if (field == &probe.time) return;
    for (int k = 0; k < n; ++k) offsets.push_back(static_cast<int>(field + k - buffer));
  });
  return offsets;
}

}  // namespace

MujocoTask::MujocoTask(TaskSpec spec, ModelPtr model, ActionMapping action_mapping)
    : Task(std::move(spec)), model_(std::move(model)), action_mapping_(action_mapping) {
  PBAC_CHECK(model_ != nullptr, "task {} has no model", this->spec().id);
  PBAC_CHECK(action_mapping_ == ActionMapping::kTask || this->spec().act_dim == model_->nu,
             "task {}: act_dim {} but model nu {}", this->spec().id, this->spec().act_dim,
             model_->nu);
  // dm_control takes this path for every integrator but RK4; it is kept to Euler, the one the
  // built-in models use and the tests check bit for bit (RK4 needs the whole mj_step).
  first_substep_is_step2_ =
      this->spec().post_step == PostStep::kStep1 && model_->opt.integrator == mjINT_EULER;
  for (const CoverageAxis* axis : {&this->spec().coverage.x, &this->spec().coverage.y}) {
    if (!this->spec().coverage.defined()) break;
    const int count = axis->source == CoverageAxis::Source::kBodyPos   ? model_->nbody
                      : axis->source == CoverageAxis::Source::kGeomPos ? model_->ngeom
                                                                       : model_->nq;
    PBAC_CHECK(axis->index >= 0 && axis->index < count && axis->component >= 0 &&
                   axis->component < 3 && axis->min < axis->max,
               "task {}: coverage axis '{}' reads index {} (of {}), component {}, range [{}, {}]",
               this->spec().id, axis->label, axis->index, count, axis->component, axis->min,
               axis->max);
  }
  const DataPtr probe = MakeData(*model_);
  step_input_offsets_ = StepInputOffsets(*model_, *probe);
  instance_bytes_ = static_cast<int64_t>(sizeof(mjData)) + probe->nbuffer +
                    static_cast<int64_t>(sizeof(mjtNum)) * probe->nstack +
                    static_cast<int64_t>(sizeof(double)) * FieldsSize(*model_, Fields::kStepInputs);
}

std::unique_ptr<EnvInstance> MujocoTask::MakeInstance() const {
  return std::make_unique<MujocoEnvInstance>(*this);
}

void MujocoTask::GatherStepInputs(const mjData* d, double* out) const noexcept {
  const auto* buffer = static_cast<const mjtNum*>(d->buffer);
  out[0] = d->time;
  for (size_t k = 0; k < step_input_offsets_.size(); ++k) out[1 + k] = buffer[step_input_offsets_[k]];
}

bool MujocoTask::AdvancePhysics(mjData* d, double* last_substep_inputs) const noexcept {
  const mjModel* m = model_.get();
  for (int i = 0; i < spec().frame_skip; ++i) {
    if (last_substep_inputs != nullptr && i == spec().frame_skip - 1) {
      GatherStepInputs(d, last_substep_inputs);
    }
    if (i == 0 && first_substep_is_step2_) {
      mj_step2(m, d);
    } else {
      mj_step(m, d);
    }
    if (PhysicsFaultWarnings(*d) != 0) [[unlikely]] return false;
  }
  RunPostStep(d);
  // The PostStep can find a fault too: mj_step1 checks the integrated qpos and qvel, and the
  // collision pass of mj_step1 or mj_forward can overflow the contact capacity.
  return PhysicsFaultWarnings(*d) == 0;
}

void MujocoTask::RunPostStep(mjData* d) const noexcept {
  switch (spec().post_step) {
    case PostStep::kNone: break;
    case PostStep::kRnePostConstraint: mj_rnePostConstraint(model_.get(), d); break;
    case PostStep::kStep1: mj_step1(model_.get(), d); break;
    case PostStep::kRnePostConstraintForward:
      mj_rnePostConstraint(model_.get(), d);
      mj_forward(model_.get(), d);
      break;
  }
}

MujocoEnvInstance::MujocoEnvInstance(const MujocoTask& task)
    : task_(task), data_(MakeData(task.model())), last_inputs_(FieldsSize(task.model(), Fields::kStepInputs)) {}

namespace {

double ReadCoverageAxis(const CoverageAxis& axis, const mjData& d) {
  switch (axis.source) {
    case CoverageAxis::Source::kQpos: return d.qpos[axis.index];
    case CoverageAxis::Source::kBodyPos: return d.xpos[3 * axis.index + axis.component];
    case CoverageAxis::Source::kGeomPos: return d.geom_xpos[3 * axis.index + axis.component];
    case CoverageAxis::Source::kQposAngle: {
      const double a = std::remainder(d.qpos[axis.index] - axis.offset, 2.0 * std::numbers::pi);
      return a >= std::numbers::pi ? a - 2.0 * std::numbers::pi : a;
    }
  }
  return 0.0;
}

}  // namespace

bool MujocoEnvInstance::Project(float* xy) const noexcept {
  const CoverageProjection& c = task_.spec().coverage;
  if (!c.defined()) return false;
  xy[0] = static_cast<float>(ReadCoverageAxis(c.x, *data_));
  xy[1] = static_cast<float>(ReadCoverageAxis(c.y, *data_));
  return true;
}

void MujocoEnvInstance::Reset(core::RngStream& rng, float* obs) noexcept {
  reset_rng_before_ = rng.state();
  last_op_ = LastOp::kReset;
  task_.Reset(data_.get(), rng, obs);
}

StepOutcome MujocoEnvInstance::Step(const float* action, float* obs) noexcept {
  mjData* d = data_.get();
  task_.ApplyAction(d, action);
  const PreStep pre = task_.BeforeStep(d);
  // Written only when it changes: while an env keeps stepping, this object is then only read,
  // and its cache line is not dirtied on whichever thread steps the env (see VecEnv::Slot).
  if (last_op_ != LastOp::kStep) last_op_ = LastOp::kStep;
  double* keep_inputs = task_.replays_last_substep() ? last_inputs_.data() : nullptr;
  if (!task_.AdvancePhysics(d, keep_inputs)) return StepOutcome::PhysicsFault();
  return task_.AfterStep(d, pre, action, obs);
}

// State record: u64 last op, the reset stream state, the step inputs that rebuild the data (see
// the header), the end state.
size_t MujocoEnvInstance::state_bytes() const {
  return sizeof(uint64_t) + sizeof(core::RngStream::State) +
         sizeof(double) * (last_inputs_.size() +
                           static_cast<size_t>(FieldsSize(task_.model(), Fields::kEndState)));
}

void MujocoEnvInstance::SaveState(std::span<std::byte> out) const {
  PBAC_CHECK(out.size() == state_bytes(), "env state needs {} bytes, got {}", state_bytes(),
             out.size());
  std::byte* p = out.data();
  const auto op = static_cast<uint64_t>(last_op_);
  std::memcpy(p, &op, sizeof op);
  p += sizeof op;
  std::memcpy(p, &reset_rng_before_, sizeof reset_rng_before_);
  p += sizeof reset_rng_before_;
  std::vector<double> inputs = last_inputs_;
  if (!task_.replays_last_substep()) task_.GatherStepInputs(data_.get(), inputs.data());
  std::memcpy(p, inputs.data(), sizeof(double) * inputs.size());
  p += sizeof(double) * inputs.size();
  std::vector<double> end(FieldsSize(task_.model(), Fields::kEndState));
  Gather(task_.model(), data_.get(), Fields::kEndState, end.data());
  std::memcpy(p, end.data(), sizeof(double) * end.size());
}

bool MujocoEnvInstance::LoadState(std::span<const std::byte> in, const core::StreamKey& reset_key) {
  PBAC_CHECK(in.size() == state_bytes(), "env state needs {} bytes, got {}", state_bytes(),
             in.size());
  const mjModel& m = task_.model();
  mjData* d = data_.get();
  const std::byte* p = in.data();
  uint64_t op = 0;
  std::memcpy(&op, p, sizeof op);
  p += sizeof op;
  core::RngStream::State before;
  std::memcpy(&before, p, sizeof before);
  p += sizeof before;
  std::vector<double> inputs(last_inputs_.size()), end(FieldsSize(m, Fields::kEndState));
  std::memcpy(inputs.data(), p, sizeof(double) * inputs.size());
  p += sizeof(double) * inputs.size();
  std::memcpy(end.data(), p, sizeof(double) * end.size());
  const auto finite = [](const std::vector<double>& v) {
    return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
  };
  if (op > static_cast<uint64_t>(LastOp::kStep) || !finite(inputs) || !finite(end)) {
    core::Fail(core::ErrorKind::kInputData,
               "{}: a saved env state holds an unknown record or a non-finite value",
               task_.spec().id);
  }
  last_op_ = static_cast<LastOp>(op);
  reset_rng_before_ = before;
  last_inputs_ = inputs;
  switch (last_op_) {
    case LastOp::kNone: mj_resetData(&m, d); break;
    case LastOp::kReset: {
      core::RngStream rng(reset_key);
      rng.set_state(before);
      std::vector<float> obs(task_.spec().obs_dim);
      task_.Reset(d, rng, obs.data());
      break;
    }
    case LastOp::kStep:
      mj_resetData(&m, d);
      Scatter(m, inputs.data(), Fields::kStepInputs, d);
      if (task_.replays_last_substep()) mj_step(&m, d);
      task_.RunPostStep(d);
      break;
  }
  std::vector<double> rebuilt(end.size());
  Gather(m, d, Fields::kEndState, rebuilt.data());
  if (std::memcmp(rebuilt.data(), end.data(), sizeof(double) * end.size()) == 0) return true;
  // Another MuJoCo build: set the saved end state itself; derived fields are recomputed.
  Scatter(m, end.data(), Fields::kEndState, d);
  mj_forward(&m, d);
  return false;
}

void ResetAroundInitialState(const mjModel& m, mjData* d, core::RngStream& rng, double pos_noise,
                             VelocityNoise velocity_noise, double vel_noise) {
  mj_resetData(&m, d);
  for (int i = 0; i < m.nq; ++i) d->qpos[i] = m.qpos0[i] + rng.Uniform(-pos_noise, pos_noise);
  for (int i = 0; i < m.nv; ++i) {
    d->qvel[i] = velocity_noise == VelocityNoise::kUniform ? rng.Uniform(-vel_noise, vel_noise)
                                                           : vel_noise * rng.Normal();
  }
}

CoverageProjection QposCoverage(std::string x_label, double x_min, double x_max,
                                std::string y_label, double y_min, double y_max) {
  return {.x = {.label = std::move(x_label), .source = CoverageAxis::Source::kQpos, .index = 0,
                .min = x_min, .max = x_max},
          .y = {.label = std::move(y_label), .source = CoverageAxis::Source::kQpos, .index = 1,
                .min = y_min, .max = y_max}};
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

ModelPtr LoadTaskModel(const TaskRequest& request,
                       std::span<const std::string_view> builtin_includes) {
  if (request.options.model_file) return LoadModelFile(*request.options.model_file);
  std::vector<ModelText> includes;
  for (std::string_view file : builtin_includes) includes.push_back({file, BuiltinModelXml(file)});
  return CompileModel(request.model, BuiltinModelXml(request.model), includes);
}

std::string TaskModelName(const TaskRequest& request) {
  return request.options.model_file ? *request.options.model_file : std::string(request.model);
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
