// What every actor-critic algorithm here shares: its validated config, its dimensions, one
// critic ensemble, one actor, the update counter and the named metrics of the last update, with
// the Agent overrides that only read them. An algorithm derives from
// ActorCriticAgent<ItsConfig, ItsMetricList>, says how its critics and actor are built in one
// function (ActorCriticParts), and keeps only its own state, target, losses and acting rule.
//
//   ActorCriticParts PartsOf(const Td3Config& c, const AgentDims& d) { return {...}; }
//   Td3::Td3(const Td3Config& c, const AgentDims& d) : ActorCriticAgent(c, d, PartsOf), ... {}
//   int64_t Td3::BytesNeeded(const Td3Config& c, const AgentDims& d) {
//     return ActorCriticBytes(PartsOf(c, d), d);
//   }
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "agents/agent.h"
#include "agents/common.h"
#include "agents/critic_ensemble.h"
#include "agents/multi_head_actor.h"
#include "core/config.h"

namespace pbac::agents {

// How an algorithm's critics and actor are built, and the most rows each serves at once.
struct ActorCriticParts {
  CriticEnsembleConfig critics;
  int critic_rows = 0;  // usually the batch size
  ActorConfig actor;
  int actor_rows = 0;  // usually ActorRows(dims, batch_size)

  // The usual rows: critics for an update batch, the actor for updates, acting and evaluation.
  static ActorCriticParts ForBatch(const CriticEnsembleConfig& critics, const ActorConfig& actor,
                                   const AgentDims& dims, int batch_size) {
    return {critics, batch_size, actor, ActorRows(dims, batch_size)};
  }
};

// Agent::BytesNeeded of the parts, with the usual bound on the algorithm's own scratch vectors
// (CriticActorAgentBytes).
inline int64_t ActorCriticBytes(const ActorCriticParts& parts, const AgentDims& dims) {
  return CriticActorAgentBytes(parts.critics, parts.critic_rows, parts.actor, parts.actor_rows,
                               dims);
}

// MetricList: a std::array<Metric, N> (fixed names) or std::vector<Metric> (a family whose
// members append their own), filled by the algorithm after each update.
template <class Config, class MetricList>
class ActorCriticAgent : public Agent {
 public:
  using PartsFunction = ActorCriticParts (*)(const Config&, const AgentDims&);

  std::vector<std::string> MetricNames() const override { return NamesOf(metric_list_); }
  int batch_size() const override { return config_.batch_size; }
  int64_t num_updates() const override { return update_index_; }
  CriticEnsemble& critics() override { return critics_; }
  MultiHeadActor& actor() override { return actor_; }
  const CriticEnsemble& critics() const { return critics_; }
  const MultiHeadActor& actor() const { return actor_; }
  const Config& config() const { return config_; }

 protected:
  // Validates `config` before anything is built (Config::Validate: core::Error(kUsage)), then
  // builds the critics and the actor from parts(config, dims) (MakeCritics, MakeActor: the
  // same initial parameters for every algorithm with the same networks), and requires at
  // least one env.
  ActorCriticAgent(const Config& config, const AgentDims& dims, PartsFunction parts)
      : config_((config.Validate(), config)),
        dims_(dims),
        critics_(MakeCritics(parts(config_, dims_).critics, dims_,
                             parts(config_, dims_).critic_rows)),
        actor_(MakeActor(parts(config_, dims_).actor, dims_, parts(config_, dims_).actor_rows)) {
    core::RequireConfig(dims_.num_envs >= 1, "env.num_envs", dims_.num_envs, "an integer >= 1");
  }

  Config config_;
  AgentDims dims_;
  CriticEnsemble critics_;
  MultiHeadActor actor_;
  int64_t update_index_ = 0;
  MetricList metric_list_;  // the last update's metrics, by name
};

}  // namespace pbac::agents
