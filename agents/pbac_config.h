// PBAC hyperparameters and switches (algorithms.md §2.7, §2.8). Defaults are "PBAC-paper":
// K = 10 critics and soft actor heads, κ = 0.05, σ0² = 1, variance clamp 1e-6, posterior
// sampling rate 5, learned α from 1.0 with target entropy −A, crelu + LayerNorm 3x256,
// Adam 3e-4, batch 256, γ = 0.99, τ = 0.005.
//
// Reproducing the authors' code bases:
//   ObjectRL (PBAC-OR): head_resample = kEveryCall, target_head = kFreshUniform,
//     actor_loss = kSingleRandomHeadMinAll, eval_action = kMeanOfOneSamplePerHead,
//     relu without LayerNorm.
//   PAC (PBAC-det): actor_kind = kDeterministic, num_critics = 2, target_init = kIndependent,
//     eval_action = kMeanOfHeadMeans.
#pragma once

#include <optional>

#include "agents/actor_critic_config.h"
#include "agents/critic_ensemble.h"
#include "agents/head_schedule.h"
#include "agents/multi_head_actor.h"
#include "agents/network_config.h"
#include "core/settings.h"

namespace pbac::agents {

// Which head feeds the Bellman target.
enum class TargetHead {
  kActive,        // the active exploration head (env 0's when there are several envs)
  kFreshUniform,  // a fresh uniform head per update (ObjectRL)
};

enum class ActorLoss {
  kPerHeadOwnCritic,        // head k scored by critic k, all heads every update (paper)
  kSingleRandomHeadMinAll,  // one fresh head, min over all critics (ObjectRL/SAC)
};

enum class EvalAction {
  kMeanOfHeadMeans,          // (1/K) Σ_k tanh(μ_k): deterministic (project default, PAC)
  kMeanOfOneSamplePerHead,   // one sample per head, averaged (ObjectRL)
  kMeanOfHeadEvalActions,    // per head the mean of 100 samples of tanh(u), averaged
};

struct PbacConfig : ActorCriticLearning, EntropyTuning {
  int num_critics = 10;  // K: critics and actor heads
  double bootstrap_rate = 0.05;
  double prior_variance = 1.0;
  double variance_clamp = 1e-6;
  // Ablations of the critic loss (§2.3): false drops kl_term (resp. var_offset) from the loss
  // and its gradient; the critic's kl_term / var_offset metrics still report the term's value
  // (kernels::PbacLossConfig).
  bool loss_kl_term = true;
  bool loss_var_offset = true;
  int posterior_sampling_rate = 5;
  bool learn_alpha = true;
  NetworkConfig actor_network;
  NetworkConfig critic_network;
  HeadResample head_resample = HeadResample::kPsrAndEpisode;
  TargetHead target_head = TargetHead::kActive;
  ActorLoss actor_loss = ActorLoss::kPerHeadOwnCritic;
  ActorKind actor_kind = ActorKind::kSoft;
  EvalAction eval_action = EvalAction::kMeanOfHeadMeans;
  TargetInit target_init = TargetInit::kCopy;

  void Validate() const;  // throws core::Error(kUsage) naming the model.* key
};

// The model.* keys of PBAC (and training.gamma / tau) bound to `c`.
void RegisterSettings(core::Settings& s, PbacConfig& c);

}  // namespace pbac::agents
