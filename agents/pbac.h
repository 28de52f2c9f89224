// PBAC, the PAC-Bayesian actor-critic (algorithms.md §2), "PBAC-paper" by default (§2.8).
//
//   agents::Pbac agent(config, {.obs_dim = 11, .act_dim = 3, .num_envs = 1, .max_eval_batch = 10});
//   agent.Act(pool, obs, episode_start, actions);     // training: per-env posterior head
//   agent.Update(pool, replay_batch);                 // one gradient step of everything
//   agent.ActEval(pool, eval_obs, eval_actions);      // Bayesian model average of the heads
//
// One update (§2.8): (1) target y_kb = r_b + γ(1−d_b)(Q̄_k(s'_b, a'_b) − α log π_j(a'_b|s'_b))
// with a' from head j (the active head, or a fresh one); (2) critic: q = Q_k(s, a), PAC-Bayes
// loss with a fresh Bernoulli(1−κ) mask per (critic, sample, update), one Adam step; (3) actor:
// every head k samples ã_kb ~ π_k(s_b), L_π = (1/KB) Σ [α log π_k − Q_k(s_b, ã_kb)] through the
// updated critics, one Adam step (or ObjectRL's single random head against the min of all
// critics); (4) α: L_α = −mean[α (log π + H̄)] over the actor-loss log-probs, one Adam step on
// log α; (5) Polyak τ on all target critics.
// With several training envs each env keeps its own head schedule; the Bellman target uses the
// active head of env 0 (target_head = kActive), so a single-env run is exactly the paper's.
// Randomness: masks, target noise and actor-loss noise are addressed by the update index
// (core::RandomBlock), acting noise and head draws come from per-env streams: results do not
// depend on the thread count. A non-finite loss throws core::Error(kNumerical) naming the update.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "agents/actor_critic_agent.h"
#include "agents/agent.h"
#include "agents/critic_ensemble.h"
#include "agents/entropy_temperature.h"
#include "agents/head_schedule.h"
#include "agents/multi_head_actor.h"
#include "agents/pbac_config.h"
#include "agents/policy_noise.h"
#include "agents/replay_buffer.h"
#include "agents/update_phases.h"
#include "core/parallel.h"
#include "core/phase_timer.h"
#include "core/rng.h"
#include "core/tensor_view.h"

namespace pbac::agents {

struct PbacUpdateMetrics {
  double critic_loss = 0, emp = 0, kl_term = 0, var_offset = 0;
  int64_t variance_clamped = 0;
  double actor_loss = 0, alpha_loss = 0, alpha = 0;
  double q_mean = 0, target_mean = 0, log_pi_mean = 0;
};

class Pbac final : public ActorCriticAgent<PbacConfig, std::array<Metric, 10>> {
 public:
  Pbac(const PbacConfig& config, const AgentDims& dims);
  // The bytes the constructor allocates, estimated before anything is (agent.h).
  static int64_t BytesNeeded(const PbacConfig& config, const AgentDims& dims);

  // Act: the training action for every env, obs [N x S] -> actions [N x A]; episode_start[i]
  // marks the first action of a new episode in env i (it triggers a head resample).
  // ActEval: the evaluation action (config.eval_action) for up to max_eval_batch rows; row r's
  // noise (when the variant samples) comes from the stream (seed, kEvalNoise,
  // (evaluation << 32) | r) of the evaluation last begun (0 before any BeginEvaluation).
  // Export: actor (K heads in the last layer), critic.k, critic_target.k, log_alpha; metadata:
  // dims, num_critics, actor_kind and both topologies; eval_action informs.
  PBAC_AGENT_ACTING_AND_EXPORT();
  // Starts evaluation number `evaluation`: its noise never depends on earlier (or abandoned)
  // evaluations, so an evaluation cut short by a signal can be rerun exactly after a resume.
  void BeginEvaluation(uint64_t evaluation) override;
  // An update (ActorCriticAgent::Update) is one gradient step of critics, actor, α and targets
  // on a replay batch. Metrics: critic_loss, emp, kl_term, var_offset, actor_loss, alpha_loss,
  // alpha, qf_mean, target_mean, log_pi_mean (last_metrics() has them typed).
  const PbacUpdateMetrics& last_metrics() const { return last_; }

  double alpha() const;
  double target_entropy() const { return temperature_.target_entropy(); }
  HeadSchedule& head_schedule() { return schedule_; }
  std::span<float> log_alpha() { return temperature_.log_alpha(); }
  std::span<const float> log_alpha() const { return temperature_.log_alpha(); }

 private:
  // Everything Update, Act and ActEval change, as checkpoint sections: critics and targets with
  // Adam, actor with Adam, log α with its Adam, the head schedule, every noise stream and the
  // update count. After LoadState into an agent built with the same config, dims and seed, the
  // agent continues exactly as the saved one would have.
  void VisitState(StateVisit& v) override;
  // The update's steps (ActorCriticAgent::Update): the critics' Bellman targets (y_), their
  // PAC-Bayes loss step, the actor's and α's step, the critic targets' Polyak step.
  PBAC_ACTOR_CRITIC_UPDATE_STEPS();
  void ListMetrics() override;  // last_ and metric_list_ from pending_
  void UpdateActorAndAlpha(core::ThreadPool& pool, const SampledBatch& batch,
                           PbacUpdateMetrics& m, core::PhaseTimer* timer);
  // The actor objective of model.actor_loss on the actor's current sample (a_all_, log_pi_all_):
  // its loss, its gradients added into d_a_ and d_log_pi_ (zeroed by the caller), and the log π
  // it averages in log_pi_selected_ (num_log_pi of them).
  struct ActorObjective {
    double loss = 0;
    int64_t num_log_pi = 0;
  };
  ActorObjective PerHeadOwnCriticObjective(core::ThreadPool& pool, const SampledBatch& batch,
                                           double alpha);
  ActorObjective MinOverCriticsObjective(core::ThreadPool& pool, const SampledBatch& batch,
                                         double alpha);

  HeadSchedule schedule_;
  core::RngStream target_head_rng_;
  PolicyNoise noise_;
  EntropyTemperature temperature_;
  PbacUpdateMetrics last_;
  PbacUpdateMetrics pending_;  // the current update's, until ListMetrics
  // Update buffers, sized for batch_size.
  std::vector<int> heads_;
  std::vector<float> eps_row_, next_action_, next_log_pi_, q_next_, y_, q_, dq_;
  std::vector<float> eps_all_, a_all_, log_pi_all_, critic_actions_, q_pi_, dq_pi_;
  std::vector<float> d_critic_actions_, d_a_, d_log_pi_, log_pi_selected_;
  // Acting buffers, sized for max(num_envs, max_eval_batch).
  std::vector<float> act_eps_, head_means_;
  std::vector<double> action_sum_;
};

}  // namespace pbac::agents
