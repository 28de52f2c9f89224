// The algorithms `pbac train --model.name NAME` knows, one line each in registry.cc.
//
//   std::unique_ptr<agents::AgentConfig> config = agents::MakeAgentConfig("redq");
//
// Adding an algorithm: its file (config struct, RegisterSettings, the Agent subclass) and one
// line in kAlgorithms.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "agents/agent.h"

namespace pbac::agents {

struct AlgorithmInfo {
  std::string_view name;
  std::string_view summary;  // one line for `pbac algorithms` and the help
  std::unique_ptr<AgentConfig> (*make_config)(std::string_view name);
};

std::span<const AlgorithmInfo> Algorithms();
std::vector<std::string> AlgorithmNames();
// The default configuration of `name`; an unknown name is core::Error(kUsage) listing the known
// ones and the closest.
std::unique_ptr<AgentConfig> MakeAgentConfig(std::string_view name);

}  // namespace pbac::agents
