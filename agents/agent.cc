#include "agents/agent.h"

#include "core/config.h"

namespace pbac::agents {

void RequireValidDims(const AgentDims& dims) {
  core::RequireConfig(dims.num_envs >= 1, "env.num_envs", dims.num_envs, "an integer >= 1");
  core::RequireConfig(dims.batch_size >= 1, "training.batch_size", dims.batch_size,
                      "an integer >= 1");
}

std::vector<std::string> NamesOf(std::span<const Metric> metrics) {
  std::vector<std::string> names;
  for (const Metric& m : metrics) names.emplace_back(m.name);
  return names;
}

void Agent::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  StateVisit v(w, prefix);
  // A writing visit only reads the members it is handed: VisitState is non-const because the
  // same pass reads a checkpoint back into them.
  const_cast<Agent*>(this)->VisitState(v);
}

void Agent::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  StateVisit v(r, prefix);
  VisitState(v);
}

}  // namespace pbac::agents
