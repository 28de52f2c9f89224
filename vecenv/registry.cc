#include "vecenv/registry.h"

#include "core/error.h"
#include "core/strings.h"
#include "vecenv/task.h"

namespace pbac::vecenv {

#define PBAC_TASK(id, factory, variant) std::shared_ptr<const Task> factory(const TaskRequest&);
#include "vecenv/tasks/tasks.inc"
#undef PBAC_TASK

namespace {

struct Entry {
  std::string_view id;
  std::shared_ptr<const Task> (*factory)(const TaskRequest&);
  std::string_view variant;
};

constexpr Entry kEntries[] = {
#define PBAC_TASK(id, factory, variant) {id, &factory, variant},
#include "vecenv/tasks/tasks.inc"
#undef PBAC_TASK
};

}  // namespace

std::vector<std::string> TaskIds() {
  std::vector<std::string> ids;
  for (const Entry& e : kEntries) ids.emplace_back(e.id);
  return ids;
}

std::shared_ptr<const Task> MakeTask(std::string_view id, const TaskOptions& options) {
  for (const Entry& e : kEntries) {
    if (e.id == id) return e.factory(TaskRequest{e.id, e.variant, options});
  }
  const auto ids = TaskIds();
  const std::string closest = core::ClosestMatch(id, ids);
  core::Fail(core::ErrorKind::kUsage, "unknown env '{}'{}; known envs: {}", id,
             closest.empty() ? "" : "; did you mean '" + closest + "'?", core::JoinComma(ids));
}

void RequireNoTaskOptions(const TaskRequest& request) {
  if (request.options.delay) {
    core::Fail(core::ErrorKind::kUsage, "env.delay is set, but env {} has no position delay",
               request.id);
  }
  if (request.options.ctrl_cost_weight) {
    core::Fail(core::ErrorKind::kUsage,
               "env.ctrl_cost_weight is set, but env {} has no control-cost weight", request.id);
  }
}

}  // namespace pbac::vecenv
