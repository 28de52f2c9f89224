// TD3, twin delayed DDPG (algorithms.md §9), on the shared critic ensemble and a deterministic
// tanh actor with a Polyak target.
//
// One update u on a batch (s, a, r, s', d):
//   1. target: ε ~ N(0, σ_t²) clipped to ±c (noise (seed, kTargetNoise, 0) at block u),
//        a' = clip(μ̄(s') + ε, −1, 1),  y_b = r_b + γ(1 − d_b) min_k Q̄_k(s'_b, a'_b)
//      with the target actor μ̄ (standard TD3; target_policy = online uses the online actor μ,
//      as ObjectRL's act_target does);
//   2. critic: L_Q = Σ_k (1/B) Σ_b (Q_k(s_b, a_b) − y_b)², one Adam step;
//   3. every policy_delay-th update (u % policy_delay == 0): L_π = −mean_b Q_1(s_b, μ(s_b))
//      (the first critic only), one Adam step, then the target actor's Polyak step;
//   4. the critic targets' Polyak step: every update (ObjectRL, target_update = every_update) or
//      with the actor step only (the original TD3, with_actor).
// Acting: a = clip(μ(s) + N(0, σ_e²), −1, 1), noise from per-env streams (seed, kPolicyNoise,
// env); evaluation: μ(s). Defaults: ObjectRL's: 2 critics, relu 3 x 256 without LayerNorm,
// σ_e = 0.1, σ_t = 0.2, c = 0.5, policy_delay 2, the actor μ = tanh(o) without PAC's clamp.
//
// Export (safetensors): actor.{l} (out A: μ = tanh(out)), actor_target.{l}, critic.{k}.{l},
// critic_target.{k}.{l}; metadata num_critics, target_policy.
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

enum class TargetPolicy { kTargetActor, kOnlineActor };  // online = ObjectRL's quirk
enum class CriticTargetUpdate { kEveryUpdate, kWithActor };  // every update = ObjectRL

struct Td3Config : ActorCriticLearning {
  int num_critics = 2;
  int policy_delay = 2;
  double exploration_noise = 0.1;  // σ_e
  double target_noise = 0.2;       // σ_t
  double target_noise_clip = 0.5;  // c
  TargetPolicy target_policy = TargetPolicy::kTargetActor;
  CriticTargetUpdate target_update = CriticTargetUpdate::kEveryUpdate;
  NetworkConfig actor_network = ReluNetwork();
  NetworkConfig critic_network = ReluNetwork();
  TargetInit target_init = TargetInit::kCopy;

  void Validate() const;  // throws core::Error(kUsage) naming the key
};

void RegisterSettings(core::Settings& s, Td3Config& c);

struct Td3UpdateMetrics {
  double critic_loss = 0, actor_loss = 0, q_mean = 0, target_mean = 0;
  bool actor_updated = false;  // false: actor_loss is the last actor step's
};

class Td3 final : public ActorCriticAgent<Td3Config, std::array<Metric, 4>> {
 public:
  Td3(const Td3Config& config, const AgentDims& dims);
  // The bytes the constructor allocates, estimated before anything is (agent.h).
  static int64_t BytesNeeded(const Td3Config& config, const AgentDims& dims);

  PBAC_AGENT_ACTING_AND_EXPORT();
  // Update (ActorCriticAgent::Update) reports: critic_loss, actor_loss, qf_mean, target_mean.

  const Td3UpdateMetrics& last_metrics() const { return last_; }

 private:
  void VisitState(StateVisit& v) override;
  void ListMetrics() override;
  // The update's steps (ActorCriticAgent::Update): the target with the smoothed target policy
  // (y_), the critics' MSE step, on every policy_delay-th update the actor's step and its
  // target's, and the critic targets (with_actor: on the actor's updates only).
  PBAC_ACTOR_CRITIC_UPDATE_STEPS();
  void UpdateTargets(core::ThreadPool& pool, const SampledBatch& batch,
                     core::PhaseTimer* timer) override;

  PolicyNoise noise_;
  Td3UpdateMetrics last_;
  std::vector<int> heads_;
  std::vector<float> eps_, next_action_, q_next_, y_, q_, dq_, a_pi_, q_pi_, dq_pi_, d_a_;  // q_pi_, dq_pi_: [B], the first critic
};

}  // namespace pbac::agents
