// BootDQN-P, the authors' actor-critic version of bootstrapped DQN with randomized priors
// (algorithms.md §6, ADR's "bootdqnv2").
//
// K critics Q_k = f_k + β·p_k with frozen random priors p_k (β = prior_scale = 5, "from
// Osband's bsuite"), online and target alike; a deterministic multi-head actor (crelu +
// LayerNorm trunk, K tanh heads clamped to ±0.9999), head k paired with critic k. One update u:
//   1. target: y_kb = r_b + γ(1 − d_b)·Q̄_k(s'_b, μ_k(s'_b)), each critic with its own head;
//   2. critic: L = mean_{k,b}[m_kb (Q_k(s_b, a_b) − y_kb)²] with a fresh mask
//      m ~ Bernoulli(1 − κ)^{K x B} (κ = 0.05, drawn as PBAC's: kernels::DrawBootstrapMask at
//      (seed, kBootstrapMask, 0), update u); masked entries count in the K·B; one Adam step;
//   3. actor: L_π = −(1/KB) Σ_{k,b} Q_k(s_b, μ_k(s_b)), priors included, one Adam step;
//   4. Polyak τ on the target critics (which start independent, as in ADR).
// Acting: head schedule as PBAC's (agents/head_schedule.h: resampled every 5 policy steps and at
// episode starts), deterministic action of the active head; evaluation: mean of the K heads.
// ADR ran 5 updates per env step (--training.updates_per_step 5); the default here is PBAC's 1,
// so the two are compared at the same update budget.
//
// Export: actor.{l} (out K·A, head k at k·A + j), critic.{k}.{l}, critic_target.{k}.{l},
// critic_prior.{k}.{l} (Q_k = critic_k + prior_scale · critic_prior_k; none when
// prior_scale = 0); metadata num_critics, prior_scale.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "agents/actor_critic_config.h"
#include "agents/actor_critic_agent.h"
#include "agents/agent.h"
#include "agents/critic_ensemble.h"
#include "agents/head_schedule.h"
#include "agents/multi_head_actor.h"

namespace pbac::agents {

struct BootDqnPConfig : ActorCriticLearning {
  int num_critics = 10;  // K: critics, priors and actor heads
  double prior_scale = 5.0;
  double bootstrap_rate = 0.05;
  int posterior_sampling_rate = 5;
  HeadResample head_resample = HeadResample::kPsrAndEpisode;
  NetworkConfig actor_network;   // crelu + LayerNorm 3 x 256 (ADR)
  NetworkConfig critic_network;
  TargetInit target_init = TargetInit::kIndependent;

  void Validate() const;  // throws core::Error(kUsage) naming the key
};

void RegisterSettings(core::Settings& s, BootDqnPConfig& c);

struct BootDqnPUpdateMetrics {
  double critic_loss = 0, actor_loss = 0, q_mean = 0, target_mean = 0, mask_fraction = 0;
};

class BootDqnP final : public ActorCriticAgent<BootDqnPConfig, std::array<Metric, 5>> {
 public:
  BootDqnP(const BootDqnPConfig& config, const AgentDims& dims);
  // The bytes the constructor allocates, estimated before anything is (agent.h).
  static int64_t BytesNeeded(const BootDqnPConfig& config, const AgentDims& dims);

  PBAC_AGENT_ACTING_AND_EXPORT();
  // Update (ActorCriticAgent::Update) reports: critic_loss, actor_loss, qf_mean, target_mean,
  // mask_fraction (share of kept (critic, sample) pairs).

  const BootDqnPUpdateMetrics& last_metrics() const { return last_; }
  HeadSchedule& head_schedule() { return schedule_; }
  std::span<const uint8_t> last_mask() const { return mask_; }

 private:
  void VisitState(StateVisit& v) override;
  void ListMetrics() override;
  // The update's steps (ActorCriticAgent::Update): each critic's target at its own head's next
  // action (y_), the masked critic step, each head's step against its own critic.
  PBAC_ACTOR_CRITIC_UPDATE_STEPS();

  HeadSchedule schedule_;
  BootDqnPUpdateMetrics last_;
  std::vector<int> heads_;
  std::vector<uint8_t> mask_;
  std::vector<float> head_actions_, q_next_, y_, q_, dq_, q_pi_, dq_pi_, d_head_actions_,
      head_means_;
};

}  // namespace pbac::agents
