// A task: its spec, and per-env instances that reset and step.
//
//   std::shared_ptr<const Task> task = vecenv::MakeTask("hopper", {});
//   std::unique_ptr<EnvInstance> env = task->MakeInstance();
//   env->Reset(rng, obs);                       // obs: task->spec().obs_dim floats
//   StepOutcome out = env->Step(action, obs);   // action: act_dim floats in [-1, 1]
//
// Contract:
// - A Task is immutable after construction and shared by every env (and every VecEnv) that runs
//   it; MuJoCo tasks hold the one compiled, read-only mjModel of the process for that task.
// - An EnvInstance is one env's mutable state (an mjData for MuJoCo tasks). It is used by one
//   thread at a time. Reset and Step do not allocate, throw or log on the normal path.
// - Step receives an action already validated (finite) and clipped to [-1, 1] by the caller
//   (VecEnv); the task maps it onto its control range with spec().action_scale.
// - Time limits and autoreset belong to VecEnv, not to tasks: a task only reports `terminated`.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "core/rng.h"

namespace pbac::vecenv {

// What the simulator does after the frame-skip loop, before observation and reward are read.
enum class PostStep {
  kNone,                // Gymnasium tasks whose observation and reward use no contact forces
  kRnePostConstraint,   // Gymnasium tasks that read cfrc_ext (Ant, Humanoid)
  kStep1,               // dm_control tasks: mj_step1 so kinematics match the final state
  // Meta-World v2: Gymnasium's do_simulation ends with mj_rnePostConstraint, then Meta-World's
  // step calls mj_forward before it observes (added to v2 in 2024-04), so that the observation
  // and success read the final state's kinematics. The forward is not only a read: MuJoCo 2.2.2's
  // mj_forward rewrites qacc_warmstart, which the next step's solver starts from, so dropping it
  // would change the trajectory.
  kRnePostConstraintForward,
};

// One axis of a task's state-space coverage projection (the exploration diagnostics of
// agents/train/exploration_diagnostics.h): a scalar read from the state an env step reached,
// and the range its histogram spans (values outside fall into the edge cells). MujocoTask reads
// `source`, `index`, `component` and `offset` from mjData; other tasks implement
// EnvInstance::Project themselves and use only the label and range.
struct CoverageAxis {
  enum class Source {
    kQpos,        // qpos[index]
    kBodyPos,     // xpos[3 * index + component] (world position of body `index`)
    kGeomPos,     // geom_xpos[3 * index + component]
    kQposAngle,   // qpos[index] as an angle wrapped into [-π, π) around `offset`
  };
  std::string label;  // what the axis shows, e.g. "torso x (m)"
  Source source = Source::kQpos;
  int index = 0;
  int component = 0;
  double offset = 0.0;  // kQposAngle: the angle shown as 0 (cartpole: upright, qpos π)
  double min = 0.0, max = 1.0;
};

// The task-defined 2-D projection of the state that coverage counts cells of; tasks without one
// (x.label empty) report no coverage.
struct CoverageProjection {
  CoverageAxis x, y;
  bool defined() const { return !x.label.empty(); }
};

struct TaskSpec {
  std::string id;                // registry id, e.g. "hopper-sparse"
  std::string reward_variant;    // human-readable reward, e.g. "position-delay c=0 w=0.001"
  int obs_dim = 0;
  int act_dim = 0;
  double action_scale = 1.0;     // env action = action_scale * agent action in [-1, 1]
  int frame_skip = 1;            // physics steps per env step
  double timestep = 0.0;         // physics timestep (s)
  int max_episode_steps = 1000;  // truncation limit, applied by VecEnv
  PostStep post_step = PostStep::kNone;
  CoverageProjection coverage;   // see CoverageProjection; optional
  // A step whose reward exceeds this was paid (the exploration diagnostics' rewarded episodes):
  // 0 for the 0/1 and gated sparse rewards, -1 for Meta-World's success - 1, where a success
  // step has reward 0.
  double rewarded_above = 0.0;
  // The task has a notion of success (Meta-World's info["success"]): its instances set
  // StepOutcome::success at every step, and the evaluator reports the success of each episode's
  // last step (eval/success_rate; training.stop_when_solved needs it). Tasks without one leave
  // it false and never set StepOutcome::success.
  bool has_success = false;

  double dt() const { return timestep * frame_skip; }  // seconds per env step
};

// What one env step produced besides the observation.
struct StepOutcome {
  double reward = 0.0;
  bool terminated = false;     // the MDP ended (bootstrapping stops)
  bool physics_fault = false;  // MuJoCo reset the state itself (bad qpos/qvel/qacc)
  // With TaskSpec::has_success: the task's success in the state this step reached (false after
  // a physics fault). Always false for tasks without a success notion.
  bool success = false;

  static StepOutcome PhysicsFault() { return {0.0, false, true}; }
};

class EnvInstance {
 public:
  virtual ~EnvInstance() = default;
  // Samples an initial state from `rng` and writes the first observation.
  virtual void Reset(core::RngStream& rng, float* obs) noexcept = 0;
  // Advances one env step with `action` (act_dim values in [-1, 1]) and writes the observation.
  // On a physics fault the observation is left untouched and the outcome says so. Reset (or a
  // LoadState of a reset or stepped instance) must have come first.
  virtual StepOutcome Step(const float* action, float* obs) noexcept = 0;

  // The state's coverage projection (TaskSpec::coverage) after the last Step or Reset: xy[0],
  // xy[1] as read from the state, not clamped to the axes' ranges. False when the task defines
  // no projection.
  virtual bool Project(float* /*xy*/) const noexcept { return false; }

  // Checkpoints. SaveState writes state_bytes() bytes (the same for every instance of a task);
  // LoadState rebuilds the instance from them so that its next Step and Reset give exactly the
  // bytes the saved instance would have given. `reset_key` is the key of the stream the VecEnv
  // passes to Reset for this env. Returns false when the rebuild could only be approximate (a
  // MuJoCo build other than the one that saved it: the state is set, bit-wise continuation is
  // not guaranteed). Throws core::Error(kInputData) for values no instance could hold.
  virtual size_t state_bytes() const = 0;
  virtual void SaveState(std::span<std::byte> out) const = 0;
  virtual bool LoadState(std::span<const std::byte> in, const core::StreamKey& reset_key) = 0;
};

class Task {
 public:
  explicit Task(TaskSpec spec) : spec_(std::move(spec)) {}
  virtual ~Task() = default;
  Task(const Task&) = delete;
  Task& operator=(const Task&) = delete;

  const TaskSpec& spec() const { return spec_; }
  virtual std::unique_ptr<EnvInstance> MakeInstance() const = 0;
  // About the bytes one MakeInstance() holds, without making one (the memory estimate a run
  // checks before it starts).
  virtual int64_t InstanceBytes() const = 0;

 private:
  TaskSpec spec_;
};

}  // namespace pbac::vecenv
