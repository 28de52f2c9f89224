#include "agents/agent.h"

namespace pbac::agents {

std::vector<std::string> NamesOf(std::span<const Metric> metrics) {
  std::vector<std::string> names;
  for (const Metric& m : metrics) names.emplace_back(m.name);
  return names;
}

}  // namespace pbac::agents
