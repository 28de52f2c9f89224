// The task registry: every task id, its factory and reward variant, listed once in
// vecenv/tasks/tasks.inc.
//
//   auto task = vecenv::MakeTask("hopper-verysparse", {.delay = 1.5});
//   for (const auto& id : vecenv::TaskIds()) ...
//
// Adding a task: write vecenv/tasks/<name>.cc (a factory `MakeX(const TaskRequest&)`) and, for a
// MuJoCo task, its model vecenv/models/<name>.xml; add one PBAC_TASK line per id to tasks.inc,
// naming the model; the every-task tests and benchmarks pick it up.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace pbac::vecenv {

class Task;

// Per-task options from the configuration (env.* keys). Unset means the task's default.
struct TaskOptions {
  std::optional<double> delay;             // position-delay threshold c in metres (§7.1)
  std::optional<double> ctrl_cost_weight;  // control-cost weight w
  // A user's MJCF file loaded in place of the task's built-in model (env.model_file). MakeTask
  // refuses it with core::Error(kInputData) if it cannot be read or compiled, does not fit the
  // task, has an actuator without a control range, or faults in a short load-time rollout.
  std::optional<std::string> model_file;
  // Meta-World's other settings (the Meta-World tasks only): the goal shown in the observation's
  // last 3 values (env.goal_observable; hidden by default), Meta-World's own v2 shaped reward in
  // place of success - 1 (env.dense_reward). vecenv/tasks/metaworld_sawyer.h says what each does.
  bool goal_observable = false;
  bool dense_reward = false;
};

// What a factory receives: the registry line's id, variant and built-in model file, and the
// user's options.
struct TaskRequest {
  std::string_view id;
  std::string_view variant;
  std::string_view model;  // a file of vecenv/models/ ("hopper.xml"); empty: no MuJoCo model
  TaskOptions options;
};

// Throws core::Error(kUsage) for an unknown id (naming the known ids and the closest one) or an
// option the task does not have; core::Error(kInputData) if its model does not compile.
std::shared_ptr<const Task> MakeTask(std::string_view id, const TaskOptions& options = {});

// Every registered id, in registry order.
std::vector<std::string> TaskIds();

// Throws core::Error(kUsage) naming the option if any option is set (for tasks without options).
void RequireNoTaskOptions(const TaskRequest& request);
// The same for env.delay and env.ctrl_cost_weight alone (the Meta-World tasks).
void RequireNoLocomotionOptions(const TaskRequest& request);
// The same for env.goal_observable and env.dense_reward alone (the locomotion tasks).
void RequireNoMetaWorldOptions(const TaskRequest& request);

}  // namespace pbac::vecenv
