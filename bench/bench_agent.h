// The agent a pbac-bench measurement builds: an algorithm of agents/registry.h at its defaults,
// then the request's shape (only what is given), through the algorithm's own keys, so ranges
// and cross-checks are those of `pbac train`.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "agents/agent.h"

namespace pbac::bench {

struct AgentShape {
  std::string agent = "pbac";
  std::optional<int> num_critics;  // model.num_critics; unset: the algorithm's default
  std::optional<int> batch_size;   // training.batch_size (AgentDims::batch_size); unset: 256
  std::optional<int> width;        // every model.*_hidden_dim
};

struct BenchAgent {
  std::unique_ptr<agents::AgentConfig> config;
  int num_critics;  // model.num_critics as configured; 0 when the algorithm has no such key
  int batch_size;  // the rows of its update batches (AgentDims::batch_size)
  int width;  // model.critic_hidden_dim as configured; 0 when there is no such key
};

// Throws core::Error(kUsage) for an unknown agent (listing the known ones), a shape the
// algorithm refuses ("--num-critics 1: model.num_critics: expected an integer in [2, 1024],
// got 1"), a batch size below 1, or --num-critics for an algorithm without model.num_critics.
BenchAgent MakeBenchAgent(const AgentShape& shape);

}  // namespace pbac::bench
