// What every actor-critic algorithm here shares: its validated config, its dimensions, one
// critic ensemble, one actor, the update counter and the named metrics of the last update, the
// Agent overrides that only read them, and the order of an update's steps. An algorithm derives
// from ActorCriticAgent<ItsConfig, ItsMetricList>, says how its critics and actor are built in
// one function (ActorCriticParts), and supplies its own state, its steps (target, critic loss,
// actor loss, target networks) and its acting rule.
//
//   ActorCriticParts PartsOf(const Td3Config& c, const AgentDims& d) { return {...}; }
//   Td3::Td3(const Td3Config& c, const AgentDims& d) : ActorCriticAgent(c, d, PartsOf), ... {}
//   int64_t Td3::BytesNeeded(const Td3Config& c, const AgentDims& d) {
//     return ActorCriticBytes(PartsOf(c, d), d);
//   }
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "agents/agent.h"
#include "agents/common.h"
#include "agents/critic_ensemble.h"
#include "agents/multi_head_actor.h"
#include "agents/update_phases.h"
#include "core/config.h"
#include "core/parallel.h"
#include "core/phase_timer.h"

namespace pbac::agents {

// How an algorithm's critics and actor are built, and the most rows each serves at once.
struct ActorCriticParts {
  CriticEnsembleConfig critics;
  int critic_rows = 0;  // usually the batch size
  ActorConfig actor;
  int actor_rows = 0;  // usually ActorRows(dims)

  // The usual rows: critics for an update batch, the actor for updates, acting and evaluation.
  static ActorCriticParts ForBatch(const CriticEnsembleConfig& critics, const ActorConfig& actor,
                                   const AgentDims& dims) {
    return {critics, dims.batch_size, actor, ActorRows(dims)};
  }
};

// Agent::BytesNeeded of the parts, with the usual bound on the algorithm's own scratch vectors
// (CriticActorAgentBytes).
inline int64_t ActorCriticBytes(const ActorCriticParts& parts, const AgentDims& dims) {
  return CriticActorAgentBytes(parts.critics, parts.critic_rows, parts.actor, parts.actor_rows,
                               dims);
}

// Declares, inside an algorithm's class, its overrides of the three update steps every algorithm
// defines (ActorCriticAgent::Update runs them, then UpdateTargets), so that their signature is
// written here only. Used as `PBAC_ACTOR_CRITIC_UPDATE_STEPS();`.
#define PBAC_ACTOR_CRITIC_UPDATE_STEPS()                                                        \
  void ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,                         \
                     core::PhaseTimer* timer) override;                                         \
  void StepCritics(core::ThreadPool& pool, const SampledBatch& batch,                           \
                   core::PhaseTimer* timer) override;                                           \
  void StepActor(core::ThreadPool& pool, const SampledBatch& batch,                             \
                 core::PhaseTimer* timer) override

// Declares, inside an algorithm's class, its overrides of the Agent calls every algorithm
// defines itself: acting in training and in evaluation, the export layout and the update's GEMM
// list (agent.h states their contracts). Used as `PBAC_AGENT_ACTING_AND_EXPORT();`.
#define PBAC_AGENT_ACTING_AND_EXPORT()                                                          \
  void Act(core::ThreadPool& pool, core::MatrixView<const float> obs,                           \
           std::span<const uint8_t> episode_start, core::MatrixView<float> actions) override;   \
  void ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,                       \
               core::MatrixView<float> actions) override;                                       \
  ExportLayout Export() override;                                                               \
  std::vector<GemmPass> UpdateGemms() const override

// MetricList: a std::array<Metric, N> (fixed names) or std::vector<Metric> (a family whose
// members append their own), filled by the algorithm after each update.
template <class Config, class MetricList>
class ActorCriticAgent : public Agent {
 public:
  using PartsFunction = ActorCriticParts (*)(const Config&, const AgentDims&);

  std::vector<std::string> MetricNames() const override { return NamesOf(metric_list_); }
  int batch_size() const override { return dims_.batch_size; }
  int64_t num_updates() const override { return update_index_; }
  CriticEnsemble& critics() override { return critics_; }
  MultiHeadActor& actor() override { return actor_; }
  const CriticEnsemble& critics() const { return critics_; }
  const MultiHeadActor& actor() const { return actor_; }
  const Config& config() const { return config_; }
  // Evaluation is deterministic unless an algorithm overrides this (its evaluation noise).
  void BeginEvaluation(uint64_t /*evaluation*/) override {}

  // One update on a replay batch: the batch checked, then ComputeTarget, StepCritics, StepActor
  // and UpdateTargets in that order (each switching the timer to its phases), the update counter
  // advanced and ListMetrics called; the metrics stay valid until the next update.
  std::span<const Metric> Update(core::ThreadPool& pool, const SampledBatch& batch,
                                 core::PhaseTimer* timer = nullptr) final {
    CheckBatch(dims_, insertion_mask_width(), batch);
    ComputeTarget(pool, batch, timer);
    StepCritics(pool, batch, timer);
    StepActor(pool, batch, timer);
    UpdateTargets(pool, batch, timer);
    core::PhaseTimer::Stop(timer);
    ++update_index_;
    ListMetrics();
    return metric_list_;
  }

 protected:
  // The steps of update number update_index_ (Update). Each throws core::Error(kNumerical)
  // naming its loss when the loss is not finite.
  virtual void ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,
                             core::PhaseTimer* timer) = 0;
  virtual void StepCritics(core::ThreadPool& pool, const SampledBatch& batch,
                           core::PhaseTimer* timer) = 0;
  virtual void StepActor(core::ThreadPool& pool, const SampledBatch& batch,
                         core::PhaseTimer* timer) = 0;
  // The target networks' Polyak steps (and whatever the algorithm does after them). By default
  // the critics' targets move at τ = config_.tau.
  virtual void UpdateTargets(core::ThreadPool& pool, const SampledBatch& /*batch*/,
                             core::PhaseTimer* timer) {
    core::PhaseTimer::Switch(timer, kPhasePolyak);
    critics_.UpdateTargets(pool, config_.tau);
  }
  // metric_list_ from the last update's results (also called by constructors and after a load).
  virtual void ListMetrics() = 0;

  // Validates `config` before anything is built (Config::Validate: core::Error(kUsage)), then
  // builds the critics and the actor from parts(config, dims) (MakeCritics, MakeActor: the
  // same initial parameters for every algorithm with the same networks); `dims` must have at
  // least one env and one batch row (RequireValidDims).
  ActorCriticAgent(const Config& config, const AgentDims& dims, PartsFunction parts)
      : config_((config.Validate(), config)),
        dims_((RequireValidDims(dims), dims)),
        critics_(MakeCritics(parts(config_, dims_).critics, dims_,
                             parts(config_, dims_).critic_rows)),
        actor_(MakeActor(parts(config_, dims_).actor, dims_, parts(config_, dims_).actor_rows)) {}

  Config config_;
  AgentDims dims_;
  CriticEnsemble critics_;
  MultiHeadActor actor_;
  int64_t update_index_ = 0;
  MetricList metric_list_;  // the last update's metrics, by name
};

}  // namespace pbac::agents
