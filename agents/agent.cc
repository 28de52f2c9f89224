#include "agents/agent.h"

namespace pbac::agents {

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
