// Soft Actor-Critic (algorithms.md §3, ObjectRL's SAC) and the engine of its family: REDQ
// (agents/redq.h) and DRND (agents/drnd.h) are this class with other defaults and hooks.
//
//   agents::Sac agent(agents::SacConfig{}, {.obs_dim = 3, .act_dim = 1});
//
// One update u on a batch (s, a, r, s', d):
//   1. target: a' ~ π(·|s') (noise (seed, kTargetNoise, 0) at block u), then
//        y_b = r_b + γ(1 − d_b)(min_{k∈I} Q̄_k(s'_b, a'_b) − α log π(a'_b|s'_b) − p_b)
//      with I all N critics, or target_subset = M of them drawn for this update (REDQ; distinct
//      or with replacement), and p the subclass's target penalty (DRND's bonus; 0 for SAC);
//   2. critic: L_Q = Σ_k (1/B) Σ_b (Q_k(s_b, a_b) − y_b)² (MSE summed over critics), one Adam
//      step on all critics;
//   3. every policy_delay-th update (u % policy_delay == 0): ã ~ π(·|s) (kActorNoise, block u),
//        L_π = mean_b[α log π(ã_b|s_b) − R_k Q_k(s_b, ã_b)],  R = min (SAC) or mean (REDQ),
//      through the updated critics, one Adam step; then L_α = −mean[α(log π + H̄)], one Adam
//      step on log α (H̄ = −A by default);
//   4. Polyak τ on all target critics, every update.
// Acting: a ~ π(·|s) from per-env streams. Evaluation: tanh(μ) (default, deterministic) or the
// mean of 100 samples of tanh(u) (ObjectRL's eval-mode head, eval_action = sample_mean).
// Networks default to ObjectRL's: relu, no LayerNorm, 3 x 256, targets copied.
//
// Export (safetensors): actor.{l} (one network, out 2A: μ then log σ), critic.{k}.{l},
// critic_target.{k}.{l}, log_alpha; metadata num_critics, eval_action (informational).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "agents/actor_critic_config.h"
#include "agents/actor_critic_agent.h"
#include "agents/agent.h"
#include "agents/critic_ensemble.h"
#include "agents/entropy_temperature.h"
#include "agents/multi_head_actor.h"
#include "agents/policy_noise.h"
#include "core/rng.h"

namespace pbac::agents {

enum class SubsetDraw { kDistinct, kWithReplacement };  // REDQ: randperm (ObjectRL), randint (ADR)
enum class CriticReduce { kMin, kMean };                // the actor objective over critics
enum class SacEvalAction { kMean, kSampleMean };        // tanh(μ); mean of 100 samples

struct SacConfig : ActorCriticLearning, EntropyTuning {
  const char* algorithm = "sac";  // the registry name (exports, messages); not a key
  int num_critics = 2;
  int target_subset = 0;  // 0: min over all critics; M: min over M drawn per update (REDQ)
  SubsetDraw subset_draw = SubsetDraw::kDistinct;
  CriticReduce actor_reduce = CriticReduce::kMin;
  int policy_delay = 1;
  bool learn_alpha = true;
  NetworkConfig actor_network = ReluNetwork();
  NetworkConfig critic_network = ReluNetwork();
  SacEvalAction eval_action = SacEvalAction::kMean;
  TargetInit target_init = TargetInit::kCopy;

  void Validate() const;  // throws core::Error(kUsage) naming the model.* key
};

// The keys of the SAC family (model.num_critics, target_subset, subset_draw, actor_reduce,
// policy_delay, the learning rates, α, both networks, eval_action, target_init).
void RegisterSettings(core::Settings& s, SacConfig& c);

struct SacUpdateMetrics {
  double critic_loss = 0, actor_loss = 0, alpha_loss = 0, alpha = 0;
  double q_mean = 0, target_mean = 0, log_pi_mean = 0;
  bool actor_updated = false;  // false: actor_loss, alpha_loss, log_pi_mean are the last step's
};

class Sac : public ActorCriticAgent<SacConfig, std::vector<Metric>> {
 public:
  Sac(const SacConfig& config, const AgentDims& dims);
  // The bytes the constructor allocates, estimated before anything is (agent.h).
  static int64_t BytesNeeded(const SacConfig& config, const AgentDims& dims);

  PBAC_AGENT_ACTING_AND_EXPORT();
  void BeginEvaluation(uint64_t evaluation) override { noise_.BeginEvaluation(evaluation); }
  // Update (ActorCriticAgent::Update) reports: critic_loss, actor_loss, alpha_loss, alpha, qf_mean,
  // target_mean, log_pi_mean, then the subclass's.

  const SacUpdateMetrics& last_metrics() const { return last_; }
  // The critics of the last target (all of them, or the drawn subset), in draw order.
  std::span<const int> last_target_members() const { return target_members_; }
  double alpha() const { return temperature_.alpha(); }
  EntropyTemperature& temperature() { return temperature_; }

 protected:
  void VisitState(StateVisit& v) override;  // Drnd adds its own after SAC's
  // Hooks of the family, all no-ops for SAC:
  // per-sample penalty p_b subtracted inside the discounted target (DRND's λ·bonus at (s', a'));
  // `penalty` has B floats, zeroed.
  virtual void TargetPenalty(core::ThreadPool& /*pool*/,
                             core::MatrixView<const float> /*next_obs*/,
                             core::MatrixView<const float> /*next_action*/, float* /*penalty*/) {}
  virtual bool has_target_penalty() const { return false; }
  // After the critic-target Polyak step (DRND's predictor step), timed as kPhaseAuxiliary.
  virtual void AuxiliaryUpdate(core::ThreadPool& /*pool*/, const SampledBatch& /*batch*/) {}
  // Extra metrics after SAC's (their names are fixed at construction).
  virtual void AppendMetrics(std::vector<Metric>& /*metrics*/) const {}

  // Also for subclasses' constructors: call once the subclass's metrics can be listed.
  void ListMetrics() override;

 private:
  // The update's steps (ActorCriticAgent::Update): the Bellman target (y_, with the family's
  // target penalty), the critics' MSE step, every policy_delay-th update the actor's and α's
  // step, then the critic targets and the family's auxiliary step.
  PBAC_ACTOR_CRITIC_UPDATE_STEPS();
  void UpdateTargets(core::ThreadPool& pool, const SampledBatch& batch,
                     core::PhaseTimer* timer) override;
  void UpdateActorAndAlpha(core::ThreadPool& pool, const SampledBatch& batch,
                           core::PhaseTimer* timer);
  void DrawTargetMembers();

  EntropyTemperature temperature_;
  PolicyNoise noise_;
  core::RngStream member_rng_;  // REDQ's target subsets
  SacUpdateMetrics last_;
  std::vector<int> target_members_, permutation_, heads_;
  std::vector<float> eps_, next_action_, next_log_pi_, q_next_, penalty_, y_, q_, dq_;
  std::vector<float> a_pi_, log_pi_, q_pi_, dq_pi_, d_a_, d_log_pi_, sample_;
  std::vector<double> action_sum_;
};

}  // namespace pbac::agents
