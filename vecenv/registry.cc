#include "vecenv/registry.h"

#include <vector>

#include "core/error.h"
#include "core/rng.h"
#include "core/strings.h"
#include "vecenv/task.h"

namespace pbac::vecenv {

#define PBAC_TASK(id, factory, variant, model) \
  std::shared_ptr<const Task> factory(const TaskRequest&);
#include "vecenv/tasks/tasks.inc"
#undef PBAC_TASK

namespace {

struct Entry {
  std::string_view id;
  std::shared_ptr<const Task> (*factory)(const TaskRequest&);
  std::string_view variant;
  std::string_view model;
};

constexpr Entry kEntries[] = {
#define PBAC_TASK(id, factory, variant, model) {id, &factory, variant, model},
#include "vecenv/tasks/tasks.inc"
#undef PBAC_TASK
};

// M8: a user model must survive a short rollout before any training starts.
constexpr int kLoadCheckSteps = 200;

void CheckModelFileRollout(const Task& task, const std::string& path) {
  const TaskSpec& spec = task.spec();
  std::unique_ptr<EnvInstance> env = task.MakeInstance();
  std::vector<float> obs(static_cast<size_t>(spec.obs_dim));
  std::vector<float> action(static_cast<size_t>(spec.act_dim));
  core::RngStream reset_rng(0, core::StreamPurpose::kTest, 0);
  core::RngStream action_rng(0, core::StreamPurpose::kTest, 1);
  env->Reset(reset_rng, obs.data());
  for (int step = 1; step <= kLoadCheckSteps; ++step) {
    for (float& a : action) a = static_cast<float>(action_rng.Uniform(-1.0, 1.0));
    const StepOutcome out = env->Step(action.data(), obs.data());
    if (out.physics_fault) {
      core::Fail(core::ErrorKind::kInputData,
                 "model {} diverges: physics fault at step {} of the load-time check", path, step);
    }
    if (out.terminated) env->Reset(reset_rng, obs.data());
  }
}

}  // namespace

std::vector<std::string> TaskIds() {
  std::vector<std::string> ids;
  for (const Entry& e : kEntries) ids.emplace_back(e.id);
  return ids;
}

std::shared_ptr<const Task> MakeTask(std::string_view id, const TaskOptions& options) {
  for (const Entry& e : kEntries) {
    if (e.id != id) continue;
    std::shared_ptr<const Task> task = e.factory(TaskRequest{e.id, e.variant, e.model, options});
    if (options.model_file) CheckModelFileRollout(*task, *options.model_file);
    return task;
  }
  const auto ids = TaskIds();
  const std::string closest = core::ClosestMatch(id, ids);
  core::Fail(core::ErrorKind::kUsage, "unknown env '{}'{}; known envs: {}", id,
             closest.empty() ? "" : "; did you mean '" + closest + "'?", core::JoinComma(ids));
}

void RequireNoTaskOptions(const TaskRequest& request) {
  RequireNoLocomotionOptions(request);
  RequireNoMetaWorldOptions(request);
}

void RequireNoLocomotionOptions(const TaskRequest& request) {
  if (request.options.delay) {
    core::Fail(core::ErrorKind::kUsage, "env.delay is set, but env {} has no position delay",
               request.id);
  }
  if (request.options.ctrl_cost_weight) {
    core::Fail(core::ErrorKind::kUsage,
               "env.ctrl_cost_weight is set, but env {} has no control-cost weight", request.id);
  }
}

void RequireNoMetaWorldOptions(const TaskRequest& request) {
  if (request.options.goal_observable || request.options.dense_reward) {
    core::Fail(core::ErrorKind::kUsage, "env.{} is set, but env {} is not a Meta-World task",
               request.options.goal_observable ? "goal_observable" : "dense_reward", request.id);
  }
}

}  // namespace pbac::vecenv
