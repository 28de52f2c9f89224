#include "agents/registry.h"

#include "agents/ben.h"
#include "agents/bootdqnp.h"
#include "agents/drnd.h"
#include "agents/pbac.h"
#include "agents/redq.h"
#include "agents/sac.h"
#include "agents/sunrise.h"
#include "agents/td3.h"
#include "core/error.h"
#include "core/strings.h"

namespace pbac::agents {
namespace {

template <typename Config, typename AgentT>
std::unique_ptr<AgentConfig> Make(std::string_view name) {
  return std::make_unique<AgentConfigOf<Config, AgentT>>(name);
}

constexpr AlgorithmInfo kAlgorithms[] = {
    {"pbac", "PAC-Bayesian actor-critic, PBAC-paper (algorithms.md §2)", &Make<PbacConfig, Pbac>},
    {"sac", "soft actor-critic, ObjectRL's (§3)", &Make<SacConfig, Sac>},
    {"redq", "REDQ: 10 critics, min of 2 drawn, 20 updates per step (§4)", &Make<RedqConfig, Sac>},
    {"td3", "TD3 with the target actor (§9)", &Make<Td3Config, Td3>},
    {"drnd", "DRND: SAC with the distillation bonus subtracted in the target (§5)",
     &Make<DrndConfig, Drnd>},
    {"bootdqnp", "BootDQN-P: K critics with frozen priors, head k with critic k (§6)",
     &Make<BootDqnPConfig, BootDqnP>},
    {"ben", "BEN as the authors adapted it: Gaussian critics + one deterministic (§7)",
     &Make<BenConfig, Ben>},
    {"sunrise", "SUNRISE: 5 SAC members, weighted backups, UCB acting (§8)",
     &Make<SunriseConfig, Sunrise>},
};

}  // namespace

std::span<const AlgorithmInfo> Algorithms() { return kAlgorithms; }

std::vector<std::string> AlgorithmNames() {
  std::vector<std::string> names;
  for (const AlgorithmInfo& a : kAlgorithms) names.emplace_back(a.name);
  return names;
}

std::unique_ptr<AgentConfig> MakeAgentConfig(std::string_view name) {
  for (const AlgorithmInfo& a : kAlgorithms) {
    if (a.name == name) return a.make_config(a.name);
  }
  const std::vector<std::string> known = AlgorithmNames();
  const std::string closest = core::ClosestMatch(name, known);
  core::Fail(core::ErrorKind::kUsage, "model.name = {}: unknown algorithm; known: {}{}", name,
             core::JoinComma(known), closest.empty() ? "" : "; did you mean " + closest + "?");
}

}  // namespace pbac::agents
