// SUNRISE (algorithms.md §8; Lee et al., the official pokaxpoka/sunrise OpenAIGym_SAC code): an
// ensemble of N = 5 SAC agents, each with its own actor, 2 critics with targets and log α, all
// run as one fused ensemble (N independent actor networks, 2N critics: member i owns critics
// 2i and 2i + 1).
//
// Masks: each transition carries m_i ~ Bernoulli(0.5) per member, drawn once at insertion
// (Agent::DrawInsertionMasks, stream (seed, kBootstrapMask, 1)) and stored in the replay
// buffer; if all are 0, one uniform member gets 1. One update u:
//   1. weighted target: a'_i ~ π_i(·|s') (kTargetNoise, block u), q̄ = the 2N target critics
//      with member i's critics at a'_i; σ_b = population std of the 2N values,
//      w_b = sigmoid(−T σ_b) + 0.5 (T = temperature = 20);
//      y_ib = r_b + γ(1 − d_b)(min_j Q̄_{i,j}(s'_b, a'_ib) − α_i log π_i(a'_ib|s'_b));
//   2. critics: L_{i,j} = Σ_b m_bi w_b (Q_{i,j}(s_b, a_b) − y_ib)² / (Σ_b m_bi + 1), summed;
//   3. actors: L_i = Σ_b m_bi (α_i log π_i(ã_ib|s_b) − min_j Q_{i,j}(s_b, ã_ib)) / (Σ m + 1);
//   4. temperatures: L_{α,i} = −Σ_b m_bi log α_i (log π_i + H̄) / (Σ m + 1) (log α, not α, as
//      coded), one Adam step on every log α_i;
//   5. Polyak τ on all 2N target critics.
// Acting (UCB): every member proposes a_i ~ π_i(s); the one with the largest
// mean + λ·std (population) of the 2N online Q values at (s, a_i) is executed. λ = ucb_lambda
// = 1 by default: the value of the official run command (`--inference_type 1`); the paper
// reports λ ∈ {1, 10} and the PBAC paper does not say which it used (algorithms.md §14).
// λ = 0 follows the code: one uniform member per episode (per env), acting alone.
// Evaluation: the mean over members of tanh(μ_i).
// Differences from the official script, both kept to the project's protocol: the updates are
// interleaved with env steps (same 1:1 ratio, where the script collects 1000 steps then runs
// 1000 updates), and warm-up is training.warmup_steps (the script uses 1000).
// Networks: ReLU, 2 hidden layers of 256 (num_layers 3), no LayerNorm; α from 1 (log α = 0).
//
// Export: actor.{i}.{l} (member i, out 2A), critic.{2i+j}.{l}, critic_target.{2i+j}.{l},
// log_alpha [N]; metadata num_members.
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
#include "agents/head_schedule.h"
#include "agents/multi_head_actor.h"
#include "agents/policy_noise.h"
#include "kernels/optimizers.h"

namespace pbac::agents {

struct SunriseConfig : ActorCriticLearning, EntropyTuning {
  int num_members = 5;          // N
  double temperature = 20.0;    // T of the weighted backup
  double ucb_lambda = 1.0;      // λ of UCB acting; 0: one random member per episode
  double mask_probability = 0.5;
  NetworkConfig actor_network = ReluNetwork();
  NetworkConfig critic_network = ReluNetwork();

  void Validate() const;  // throws core::Error(kUsage) naming the key
};

void RegisterSettings(core::Settings& s, SunriseConfig& c);

struct SunriseUpdateMetrics {
  double critic_loss = 0, actor_loss = 0, alpha_loss = 0, alpha = 0;
  double q_mean = 0, target_mean = 0, weight_mean = 0, log_pi_mean = 0;
};

class Sunrise final : public ActorCriticAgent<SunriseConfig, std::array<Metric, 8>> {
 public:
  Sunrise(const SunriseConfig& config, const AgentDims& dims);
  // The bytes the constructor allocates, estimated before anything is (agent.h).
  static int64_t BytesNeeded(const SunriseConfig& config, const AgentDims& dims);

  PBAC_AGENT_ACTING_AND_EXPORT();
  // Update (ActorCriticAgent::Update) reports (means over members): critic_loss (L_{i,1} +
  // L_{i,2}), actor_loss, alpha_loss, alpha, qf_mean, target_mean, weight_mean (w), log_pi_mean.
  int insertion_mask_width() const override { return config_.num_members; }
  void DrawInsertionMasks(int rows, std::span<uint8_t> masks) override;

  const SunriseUpdateMetrics& last_metrics() const { return last_; }
  std::span<float> log_alpha() { return log_alpha_; }
  // The member each env acted with at the last Act call.
  std::span<const int> last_acting_members() const { return acting_; }

 private:
  void VisitState(StateVisit& v) override;
  void ListMetrics() override;
  // The actors' [N x B x A] output as the critics read it: member i's at critics 2i and 2i + 1.
  kernels::MemberRowLayout MembersTwoCriticsEach(int B) const {
    return kernels::MemberRowLayout::Grouped(B, dims_.act_dim, 2);
  }
  // The update's steps (ActorCriticAgent::Update): the weighted Bellman targets (y_, weights_), the
  // masked weighted critic step, the actors' and the temperatures' steps.
  PBAC_ACTOR_CRITIC_UPDATE_STEPS();

  double target_entropy_;
  PolicyNoise noise_;
  HeadSchedule episode_member_;  // λ = 0: the member of each env's episode
  core::RngStream mask_rng_;
  std::vector<float> log_alpha_;
  kernels::AdamState alpha_adam_;
  SunriseUpdateMetrics last_;
  std::vector<int> acting_;
  std::vector<float> eps_, a_all_, log_pi_, q_next_, q_, y_, dq_, weights_, obs_rep_, q_act_, d_a_,
      d_log_pi_, alpha_grad_, head_means_;
  std::vector<double> denominators_;
};

}  // namespace pbac::agents
