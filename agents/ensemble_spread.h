// How much an agent's ensembles disagree on a batch: the exploration diagnostics' view of the
// networks (agents/train/exploration_diagnostics.h logs it at every evaluation).
//
//   agents::EnsembleSpread s = agents::MeasureSpread(pool, agent, obs, actions);
//   s.critic_std;  // mean over rows of the std across critics of Q_k(s_b, a_b)
//   s.head_std;    // mean over rows and action dims of the std across the actor's heads
//
// Contract:
// - obs [B x S] and actions [B x A] with 1 <= B <= agent.batch_size() (the rows the networks'
//   buffers hold).
// - critic_std: (1/B) Σ_b sqrt(Σ_k (q_kb − q̄_b)² / (K − 1)) over the K online critics (with
//   BootDQN-P's priors included, the first output of BEN's mean / log-variance critics), the
//   same unbiased variance the PBAC loss uses. NaN with one critic.
// - head_std: the same across the deterministic action of every head (tanh of the mean for soft
//   heads; SUNRISE's members count as heads), averaged over rows and action dimensions. NaN
//   with one head.
// - Reading the networks changes no later result of the agent: it runs the same forwards an
//   update or an action runs first anyway, and they overwrite only caches that every update and
//   action rebuilds. Sums are in double, in row order: the numbers do not depend on the pool.
// - Allocates its scratch (it runs once per evaluation, not in the update).
#pragma once

#include <limits>

#include "agents/agent.h"
#include "core/parallel.h"
#include "core/tensor_view.h"

namespace pbac::agents {

struct EnsembleSpread {
  double critic_std = std::numeric_limits<double>::quiet_NaN();
  double head_std = std::numeric_limits<double>::quiet_NaN();
};

EnsembleSpread MeasureSpread(core::ThreadPool& pool, Agent& agent,
                             core::MatrixView<const float> obs,
                             core::MatrixView<const float> actions);

}  // namespace pbac::agents
