#include "bench/bench_agent.h"

#include <string>
#include <vector>

#include "agents/registry.h"
#include "core/error.h"
#include "core/settings.h"

namespace pbac::bench {
namespace {

constexpr std::string_view kNumCriticsKey = "model.num_critics";
constexpr std::string_view kCriticWidthKey = "model.critic_hidden_dim";

}  // namespace

BenchAgent MakeBenchAgent(const AgentShape& shape) {
  std::unique_ptr<agents::AgentConfig> config = [&] {
    try {
      return agents::MakeAgentConfig(shape.agent);
    } catch (const core::Error& e) {
      throw core::Error(core::ErrorKind::kUsage, fmt::format("--agent: {}", e.what()));
    }
  }();
  core::Settings settings;
  config->Register(settings);
  // Each of pbac-bench's flags sets the algorithm's keys through their declared ranges; errors
  // name both.
  const auto apply = [&](std::string_view flag, int value, const std::vector<std::string>& keys) {
    try {
      for (const std::string& key : keys) settings.SetInt(key, value, flag);
    } catch (const core::Error& e) {
      throw core::Error(e.kind(), fmt::format("{} {}: {}", flag, value, e.what()));
    }
  };
  if (shape.num_critics) {
    if (!settings.Has(kNumCriticsKey)) {
      core::Fail(core::ErrorKind::kUsage,
                 "--num-critics: agent {} has a fixed critic count (no {})", shape.agent,
                 kNumCriticsKey);
    }
    apply("--num-critics", *shape.num_critics, {std::string(kNumCriticsKey)});
  }
  agents::AgentDims dims;  // the batch size is a dimension of the agent, not one of its keys
  if (shape.batch_size) {
    dims.batch_size = *shape.batch_size;
    try {
      agents::RequireValidDims(dims);
    } catch (const core::Error& e) {
      throw core::Error(e.kind(), fmt::format("--batch-size {}: {}", *shape.batch_size, e.what()));
    }
  }
  if (shape.width) {
    std::vector<std::string> widths;
    for (const std::string& key : settings.Keys()) {
      if (key.ends_with("_hidden_dim")) widths.push_back(key);
    }
    apply("--width", *shape.width, widths);
  }
  config->Validate();
  const auto value_or_zero = [&](std::string_view key) {
    return settings.Has(key) ? static_cast<int>(settings.GetInt(key)) : 0;
  };
  return {std::move(config), value_or_zero(kNumCriticsKey), dims.batch_size,
          value_or_zero(kCriticWidthKey)};
}

}  // namespace pbac::bench
