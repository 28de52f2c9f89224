#include "bench/bench_agent.h"

#include <algorithm>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "agents/registry.h"
#include "core/error.h"
#include "core/settings.h"

namespace pbac::bench {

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
  const std::vector<std::string> keys = settings.Keys();
  // Each of pbac-bench's flags becomes the algorithm's keys; errors name both.
  const auto apply = [&](const char* flag, int value, const std::vector<std::string>& to) {
    std::vector<std::string> flags;
    for (const std::string& key : to) flags.push_back(fmt::format("--{}={}", key, value));
    try {
      settings.ApplyFlags(flags);
    } catch (const core::Error& e) {
      throw core::Error(e.kind(), fmt::format("{} {}: {}", flag, value, e.what()));
    }
  };
  if (shape.num_critics) {
    if (std::find(keys.begin(), keys.end(), "model.num_critics") == keys.end()) {
      core::Fail(core::ErrorKind::kUsage,
                 "--num-critics: agent {} has a fixed critic count (no model.num_critics)",
                 shape.agent);
    }
    apply("--num-critics", *shape.num_critics, {"model.num_critics"});
  }
  if (shape.batch_size) apply("--batch-size", *shape.batch_size, {"training.batch_size"});
  if (shape.width) {
    std::vector<std::string> widths;
    for (const std::string& key : keys) {
      if (key.ends_with("_hidden_dim")) widths.push_back(key);
    }
    apply("--width", *shape.width, widths);
  }
  config->Validate();
  const nlohmann::json model = settings.ToJson()["model"];
  const int critics = model.contains("num_critics") ? model["num_critics"].get<int>() : 0;
  const int width = model.contains("critic_hidden_dim") ? model["critic_hidden_dim"].get<int>() : 0;
  const int batch_size = config->batch_size();
  return {std::move(config), critics, batch_size, width};
}

}  // namespace pbac::bench
