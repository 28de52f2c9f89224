// BEN as the authors implemented it for continuous control (algorithms.md §7, ADR's
// models/ben.py): a simplified actor-critic adaptation of Bayesian exploration networks, not
// the normalising-flow BEN of Fellows et al.
//
// Critics: K members MLP(S+A -> 2) giving (μ_k, log v_k); members 0..K−2 are a Gaussian
// ensemble, member K−1 a deterministic Q-network (its log-variance is ignored). Actor: a tanh
// net (crelu + LayerNorm) with "smooth" exploration a = clamp(tanh(o) + N(0, σ²), ±0.9999)
// (σ = 0.1) when training, tanh(o) for evaluation. One update u:
//   1. target at a' = the noisy online action at s' (kTargetNoise, block u), from the K−1
//      target members: μ_e = mean μ̄_k, var_e = mean μ̄_k² − μ_e², var_a = mean clip(e^{lv̄_k},
//      1e-4, 10); y_μ = r + γ(1−d) μ_e, y_v = clip(γ²(1−d)(var_e + var_a), 0.01, 100);
//   2. critic loss with a fresh mask m ~ Bernoulli(1 − κ)^{(K−1) x B} (κ = 0.05):
//        mean_{k<K−1,b} m·KL_kb + mean_b (sg(mean_{k<K} μ_kb) − μ_{K−1,b})²,
//        KL = c·(log V_q − log V_y) + (V_y + (y_μ − μ)²)/(2 V_q) − ½,
//        V_q = clip(e^{lv}, 1e-4, 10), V_y = clip(e^{y_v}, 1e-4, 10);
//      one Adam step;
//   3. actor: L_π = −mean_b μ_{K−1}(s_b, a_b) at the noisy action (kActorNoise, block u), the
//      deterministic member alone; one Adam step, then the target actor's Polyak step;
//   4. Polyak τ on the target critics.
// The quirks of the code, each a switch with the code's behaviour as default:
//   target_variance = exp_of_variance: V_y exponentiates a variance (variance: V_y = clip(y_v));
//   kl_log_ratio = no_half: c = 1, where the Gaussian KL has c = ½ (half);
//   target_policy = online_noisy: the target actor is kept by Polyak but never read
//     (target_actor reads it, with the same smoothing noise).
// K defaults to 10 (ADR's CLI default is 2; the runs compared with PBAC's K = 10 used more).
//
// Export: actor.{l}, actor_target.{l}, critic.{k}.{l} (out 2: μ, log v), critic_target.{k}.{l};
// metadata num_critics.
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
#include "agents/multi_head_actor.h"
#include "agents/policy_noise.h"

namespace pbac::agents {

enum class BenTargetVariance { kExpOfVariance, kVariance };
enum class BenKlLogRatio { kNoHalf, kHalf };
enum class BenTargetPolicy { kOnlineNoisy, kTargetActor };

struct BenConfig : ActorCriticLearning {
  int num_critics = 10;  // K (>= 2): K−1 Gaussian members and the deterministic one
  double bootstrap_rate = 0.05;
  double exploration_noise = 0.1;  // σ
  BenTargetVariance target_variance = BenTargetVariance::kExpOfVariance;
  BenKlLogRatio kl_log_ratio = BenKlLogRatio::kNoHalf;
  BenTargetPolicy target_policy = BenTargetPolicy::kOnlineNoisy;
  NetworkConfig actor_network;  // crelu + LayerNorm 3 x 256 (ADR)
  NetworkConfig critic_network;
  TargetInit target_init = TargetInit::kIndependent;

  void Validate() const;  // throws core::Error(kUsage) naming the key
};

void RegisterSettings(core::Settings& s, BenConfig& c);

struct BenUpdateMetrics {
  double critic_loss = 0, kl_loss = 0, consistency_loss = 0, actor_loss = 0;
  double q_mean = 0, target_mean = 0, target_variance = 0;
};

class Ben final : public ActorCriticAgent<BenConfig, std::array<Metric, 7>> {
 public:
  Ben(const BenConfig& config, const AgentDims& dims);
  // The bytes the constructor allocates, estimated before anything is (agent.h).
  static int64_t BytesNeeded(const BenConfig& config, const AgentDims& dims);

  PBAC_AGENT_ACTING_AND_EXPORT();
  // Update (ActorCriticAgent::Update) reports: critic_loss (= kl_loss + consistency_loss), kl_loss,
  // consistency_loss, actor_loss, qf_mean (the deterministic member at (s, a)), target_mean (y_μ),
  // target_variance (y_v).

  const BenUpdateMetrics& last_metrics() const { return last_; }
  std::span<const uint8_t> last_mask() const { return mask_; }

 private:
  void VisitState(StateVisit& v) override;
  void ListMetrics() override;
  // a = clamp(tanh(o) + σ ε, ±0.9999) after an actor forward; keep[i] = inside the clamp.
  void NoisyActions(const float* eps, int rows, float* a, uint8_t* keep);
  // The update's steps (ActorCriticAgent::Update): the Bellman target's moments (y_mu_, v_y_), the
  // critics' masked KL and consistency step, the actor's step through the deterministic member.
  PBAC_ACTOR_CRITIC_UPDATE_STEPS();
  void UpdateTargets(core::ThreadPool& pool, const SampledBatch& batch,
                     core::PhaseTimer* timer) override;

  PolicyNoise noise_;
  BenUpdateMetrics last_;
  std::vector<int> heads_;
  std::vector<uint8_t> mask_, keep_;
  std::vector<float> eps_, next_action_, out_next_, y_mu_, v_y_, out_, d_out_, a_pi_, q_pi_,
      dq_pi_, d_a_;
};

}  // namespace pbac::agents
