// Base class of tasks simulated by MuJoCo: one compiled model, one mjData per env instance, and
// the env step shared by every such task.
//
// A task file derives from MujocoTask and writes three things, mirroring Gymnasium/dm_control:
//   Reset(d, rng, obs)                   mj_resetData, sample the state, mj_forward, observe
//   BeforeStep(d) -> PreStep             what the reward needs from the pre-step state
//   AfterStep(d, pre, action, obs)       observation, reward, termination from the post-step state
// The base class does the rest of a step, identically for every task:
//   ctrl = action_scale * action; mj_step x frame_skip, then the spec's PostStep, with the warning
//   counters checked after each call (a silent MuJoCo reset ends the step as a physics fault).
// A task whose action is not one control per actuator (Meta-World's arm: a mocap displacement and
// a gripper command) is constructed with ActionMapping::kTask and writes the step's inputs from
// the action itself in ApplyTaskAction, before the physics.
// dm_control tasks (PostStep kStep1) step as dm_control's legacy step does: with the Euler
// integrator the first substep is mj_step2 alone, because the position and velocity
// stages of the current state are already computed (by the previous step's mj_step1, or by the
// mj_forward that ends every kStep1 task's Reset: a contract of such tasks). Numerically the same
// as mj_step, without computing those stages twice (reacher's physics is 36 % cheaper).
//
// Checkpoints of an env (EnvInstance::SaveState) must rebuild mjData exactly, including the
// derived fields a task reads before they are recomputed (Ant's and Humanoid's BeforeStep read
// xpos/xipos, which mj_step leaves at the kinematics of its last substep's start). So the
// instance keeps how its data came about: after a Reset, the reset stream state before it,
// replayed with Reset; after a Step, the step inputs (time, qpos, qvel, act, ctrl,
// qacc_warmstart, userdata, mocap_pos, mocap_quat) that rebuild it:
// - PostStep kNone, kRnePostConstraint, kRnePostConstraintForward: those of the last substep,
//   gathered during every step and replayed with mj_step + PostStep on load (the derived fields
//   belong to that substep's start, or to the final state after the PostStep's mj_forward);
// - PostStep kStep1: those of the current state, gathered at save time and followed by mj_step1
//   on load (mj_step1 recomputed every derived field the next step or the task reads from the
//   current state, so nothing is kept per step).
// Per-env task state must therefore live in those fields (reacher's target is in userdata,
// Meta-World's hand target in mocap_pos). A model without mocap bodies has no mocap values, so
// its record does not change with them (checkpoints written before they were kept still load).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "vecenv/mujoco_model.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"

namespace pbac::vecenv {

// What the reward needs from the state before the step (e.g. x position for Δx/dt).
struct PreStep {
  double x = 0.0;
};

// How an env step turns the agent's action into the inputs of the physics.
enum class ActionMapping {
  kCtrl,  // ctrl[i] = action_scale * action[i], one action value per actuator (act_dim == nu)
  kTask,  // the task's ApplyTaskAction writes whatever the step needs (act_dim is the task's)
};

class MujocoTask : public Task {
 public:
  MujocoTask(TaskSpec spec, ModelPtr model, ActionMapping action_mapping = ActionMapping::kCtrl);

  const mjModel& model() const { return *model_; }
  std::unique_ptr<EnvInstance> MakeInstance() const final;
  // One mjData (its struct, main buffer and stack) and the instance's own copy of the inputs.
  int64_t InstanceBytes() const final { return instance_bytes_; }

  // Writes the inputs of one env step from `action` (act_dim values, already clipped to [-1, 1])
  // into d, as this task's env step does before AdvancePhysics: ctrl = action_scale * action for
  // ActionMapping::kCtrl, ApplyTaskAction for kTask. Used by the env step and by benchmarks.
  void ApplyAction(mjData* d, const float* action) const noexcept {
    if (action_mapping_ == ActionMapping::kTask) {
      ApplyTaskAction(d, action);
      return;
    }
    const double scale = spec().action_scale;
    for (int i = 0; i < spec().act_dim; ++i) d->ctrl[i] = scale * action[i];
  }

  // The raw physics of one env step, exactly as this task runs it: mj_step x frame_skip (the first
  // one mj_step2 for dm_control's Euler models, see above), then the PostStep call. False on a
  // physics fault (PhysicsFaultWarnings; the loop stops there). Used by the
  // env step below, and by benchmarks as the baseline that engine overhead is measured against.
  // With last_substep_inputs (as many values as the inputs of one mj_step: time, qpos, qvel,
  // act, ctrl, qacc_warmstart, userdata, mocap_pos, mocap_quat), those of the last mj_step are
  // copied there first (for checkpoints).
  bool AdvancePhysics(mjData* d, double* last_substep_inputs = nullptr) const noexcept;
  void RunPostStep(mjData* d) const noexcept;
  // True when AdvancePhysics starts with mj_step2: it then needs the position and velocity
  // stages of the current state computed (see the file comment).
  bool first_substep_is_step2() const { return first_substep_is_step2_; }
  // True when a checkpoint rebuilds a stepped env by replaying its last substep (PostStep kNone,
  // kRnePostConstraint, kRnePostConstraintForward), false when from its current state (kStep1;
  // see the file comment).
  bool replays_last_substep() const { return spec().post_step != PostStep::kStep1; }
  // The inputs of one mj_step into `out` (as many values as the file comment lists, in that
  // order): one indexed load each (a copy call per field cost 1.4 % of reacher's env step).
  void GatherStepInputs(const mjData* d, double* out) const noexcept;

  // The task's own parts of reset and step (see the file comment). No allocation, no throwing.
  virtual void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept = 0;
  virtual PreStep BeforeStep(const mjData* /*d*/) const noexcept { return {}; }
  virtual StepOutcome AfterStep(const mjData* d, const PreStep& pre, const float* action,
                                float* obs) const noexcept = 0;

 protected:
  // ActionMapping::kTask only: writes the step's inputs (ctrl, mocap_pos/quat, per-env state in
  // userdata) from the clipped action, before BeforeStep and the physics. Whatever it writes
  // must be one of the step inputs a checkpoint keeps (see the file comment).
  virtual void ApplyTaskAction(mjData* /*d*/, const float* /*action*/) const noexcept {}

 private:
  ModelPtr model_;
  ActionMapping action_mapping_;
  bool first_substep_is_step2_ = false;
  int64_t instance_bytes_ = 0;
  std::vector<int> step_input_offsets_;  // the inputs after time, as offsets into d->buffer
};

// One env of a MujocoTask. data() is exposed for tests and diagnostics (reading the state,
// injecting faults); the VecEnv that owns the instance must not be stepping it meanwhile.
class MujocoEnvInstance final : public EnvInstance {
 public:
  explicit MujocoEnvInstance(const MujocoTask& task);
  void Reset(core::RngStream& rng, float* obs) noexcept override;
  StepOutcome Step(const float* action, float* obs) noexcept override;
  bool Project(float* xy) const noexcept override;

  mjData* data() { return data_.get(); }
  const mjData* data() const { return data_.get(); }

  size_t state_bytes() const override;
  void SaveState(std::span<std::byte> out) const override;
  bool LoadState(std::span<const std::byte> in, const core::StreamKey& reset_key) override;

 private:
  enum class LastOp : uint64_t { kNone = 0, kReset = 1, kStep = 2 };

  const MujocoTask& task_;
  DataPtr data_;
  LastOp last_op_ = LastOp::kNone;
  core::RngStream::State reset_rng_before_;  // the reset stream before the last Reset
  // The inputs of the last substep of the last Step, kept only if task_.replays_last_substep().
  std::vector<double> last_inputs_;
};

// How ResetAroundInitialState perturbs the velocities.
enum class VelocityNoise { kUniform, kNormal };

// Gymnasium's locomotion reset_model: mj_resetData, then every qpos = qpos0 + U(±pos_noise),
// then every qvel = U(±vel_noise) (kUniform) or vel_noise · N(0, 1) (kNormal), drawn from `rng`
// in that order. No forward: the task runs it (after keeping whatever it observes as sampled).
void ResetAroundInitialState(const mjModel& m, mjData* d, core::RngStream& rng, double pos_noise,
                             VelocityNoise velocity_noise, double vel_noise);

// The coverage projection onto qpos[0] × qpos[1] (a torso's x and its height or y).
CoverageProjection QposCoverage(std::string x_label, double x_min, double x_max,
                                std::string y_label, double y_min, double y_max);

// Throws core::Error(kInputData) unless the model has nq, nv, nu as a task expects; `what` names
// the model in the message.
void RequireModelDims(const mjModel& m, std::string_view what, int nq, int nv, int nu);

// The model a task factory runs: with no request.options.model_file, the built-in file its
// tasks.inc line names (request.model, vecenv/builtin_models.h) compiled from memory; with one,
// that file loaded from disk (mj_loadXML, so <include> resolves relative to its folder), after
// refusing a missing path, a directory or an unreadable file. Every actuator of a user model
// must be ctrllimited with a finite range. Throws core::Error(kInputData), one line naming the
// path. `builtin_includes`: the built-in files the built-in model <include>s (see CompileModel).
ModelPtr LoadTaskModel(const TaskRequest& request,
                       std::span<const std::string_view> builtin_includes = {});

// How messages name the task's model: the user's path, or the built-in file name.
std::string TaskModelName(const TaskRequest& request);

// Throws core::Error(kInputData) naming `what` and `name` unless the model has an object of that
// type and name; returns its id.
int RequireModelObject(const mjModel& m, std::string_view what, mjtObj type, const char* name);

}  // namespace pbac::vecenv
