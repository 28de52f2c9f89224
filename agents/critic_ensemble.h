// K critics Q_k(s, a) with target copies, one Adam state and the workspaces of an update.
//
//   agents::CriticEnsemble critics({.num_critics = 10, ...}, obs_dim, act_dim, batch, init_rng);
//   critics.TargetQ(pool, next_obs, next_action, q_next);      // [K x B], target networks
//   critics.TargetQSubset(pool, next_obs, next_action, ids, 2, q);  // [2 x B], members ids
//   critics.ForwardForLoss(pool, obs, action, q);              // [K x B], online, cached
//   critics.Backward(pool, dq);                                // dL/dq -> parameter gradients
//   critics.Step(pool);                                        // one Adam step on them
//   critics.PolicyQ(pool, obs, actions_per_critic, q_pi);      // member k at its own action
//   critics.PolicyActionGrad(pool, dq_pi, d_actions);          // dQ/da for the actor loss
//   critics.UpdateTargets(pool, tau);                          // Polyak
//
// With outputs = O > 1 (BEN), every q and dq above is [K x B x O] instead of [K x B].
// All K critics live in one kernels::EnsembleMlp (one fused pass, no per-critic loop). Inputs
// are concatenated [s, a] rows (state first). Buffers are sized for `max_batch` rows at
// construction; nothing allocates afterwards. Not thread-safe: one update at a time, using the
// pool for the kernels.
#pragma once

#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "agents/network_config.h"
#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "core/tensor_view.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/optimizers.h"

namespace pbac::agents {

enum class TargetInit { kCopy, kIndependent };

// Rows [s_b, a_cb] (state first) of `copies` copies of the batch, copy-major: dst row c·B + b
// gets obs row b and actions row c·B + b ([copies x B x A]). A plain copy on the pool: any
// split gives the same bytes. The input of every (s, a) network (critics, DRND's bonus nets).
void ConcatStateActions(core::ThreadPool& pool, core::MatrixView<const float> obs,
                        const float* actions, int act_dim, int copies, float* dst);

struct CriticEnsembleConfig {
  int num_critics = 10;
  NetworkConfig network;
  kernels::AdamConfig adam;
  TargetInit target_init = TargetInit::kCopy;
  int outputs = 1;            // per member (BEN's critics output mean and log-variance: 2)
  int max_target_subset = 0;  // most members TargetQSubset / PolicyQSubset take (0: unused)
  // BootDQN-P's randomized priors: Q_k = f_k + prior_scale·p_k, p_k a frozen net of the same
  // topology drawn after the online and target nets; online and target critics alike, and
  // dQ/da includes the prior's. 0: no priors.
  double prior_scale = 0.0;
  bool per_critic_target_actions = false;  // TargetQ may take [K x B x A] actions
};

class CriticEnsemble {
 public:
  // Online parameters from `init_rng`; targets copied, or drawn from `init_rng` afterwards
  // (TargetInit::kIndependent, the PAC/ADR quirk).
  CriticEnsemble(const CriticEnsembleConfig& config, int obs_dim, int act_dim, int max_batch,
                 core::RngStream& init_rng);
  // The bytes the constructor allocates (parameters, targets, gradients, Adam state, priors,
  // workspaces, inputs), without allocating them: the memory estimate before a run starts.
  static int64_t BytesNeeded(const CriticEnsembleConfig& config, int obs_dim, int act_dim,
                             int max_batch);

  int num_critics() const { return config_.num_critics; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  const kernels::EnsembleMlp& mlp() const { return mlp_; }

  // Target networks at (s', a'): q_next [K x B].
  void TargetQ(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
               core::MatrixView<const float> next_action, float* q_next);
  // Target network k at (s'_b, a'_kb): actions [K x B x A] (per_critic_target_actions).
  void TargetQPerCritic(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
                        const float* next_actions, float* q_next);
  // Target networks `members[0..count)` (count <= max_target_subset; repeats allowed) at
  // (s', a'): q_next [count x B], row i for members[i]. Only those members are evaluated.
  void TargetQSubset(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
                     core::MatrixView<const float> next_action, const int* members, int count,
                     float* q_next);
  // Online networks at (s, a) with the cache for Backward: q [K x B].
  void ForwardForLoss(core::ThreadPool& pool, core::MatrixView<const float> obs,
                      core::MatrixView<const float> action, float* q);
  // dL/dq [K x B] (after ForwardForLoss) -> parameter gradients (overwritten, not added).
  void Backward(core::ThreadPool& pool, const float* dq);
  // One Adam step of the online networks with the gradients of the last Backward.
  void Step(core::ThreadPool& pool);

  // Member k at (s_b, a_kb): actions [K x B x A] (per-critic), q [K x B]; cached for
  // PolicyActionGrad. With shared = true, actions is [B x A] and every critic sees it.
  void PolicyQ(core::ThreadPool& pool, core::MatrixView<const float> obs, const float* actions,
               bool shared, float* q);
  // Only online members `members[0..count)` (count <= max_target_subset) at the shared actions
  // [B x A]: q [count x B], cached for PolicyActionGrad (whose dq is then [count x B]). TD3's
  // first critic, BEN's deterministic member: the others are not evaluated.
  void PolicyQSubset(core::ThreadPool& pool, core::MatrixView<const float> obs,
                     const float* actions, const int* members, int count, float* q);
  // d(Σ dq ⊙ Q)/da after PolicyQ: [K x B x A] per-critic, or [B x A] summed when shared.
  // No parameter gradients are computed (the actor step does not change the critics).
  void PolicyActionGrad(core::ThreadPool& pool, const float* dq, float* d_actions);

  void UpdateTargets(core::ThreadPool& pool, double tau);

  std::span<float> params() { return params_; }
  std::span<float> target_params() { return target_params_; }
  kernels::AdamState& adam_state() { return adam_; }
  std::span<const float> params() const { return params_; }
  std::span<const float> target_params() const { return target_params_; }
  std::span<const float> grads() const { return grads_; }
  std::span<float> prior_params() { return prior_params_; }  // empty: no priors
  std::span<const float> prior_params() const { return prior_params_; }

  // Checkpoint sections prefix.{params, target, adam.*} (agents/state_io.h).
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  int BatchOf(core::MatrixView<const float> obs) const;
  // ConcatStateActions into `dst`: one copy, or one per critic when per_critic.
  void Concat(core::ThreadPool& pool, core::MatrixView<const float> obs, const float* actions,
              bool per_critic, std::vector<float>& dst) const;
  // q += prior_scale · p(x) when there are priors; `ws` keeps the prior's cache.
  void AddPrior(core::ThreadPool& pool, const kernels::EnsembleInput& x, float* q,
                kernels::EnsembleWorkspace* ws);

  CriticEnsembleConfig config_;
  int obs_dim_, act_dim_, max_batch_;
  kernels::EnsembleMlp mlp_;
  std::vector<float> params_, target_params_, grads_;
  kernels::AdamState adam_;
  kernels::EnsembleWorkspace loss_ws_, target_ws_, policy_ws_;
  // TargetQSubset: per subset size n (index n - 1), an n-member network and its workspace.
  std::vector<kernels::EnsembleMlp> subset_mlps_;
  std::vector<kernels::EnsembleWorkspace> subset_ws_;
  std::vector<float> subset_params_, policy_subset_params_;
  std::vector<kernels::EnsembleWorkspace> policy_subset_ws_;
  int policy_subset_ = 0;  // members of the last PolicyQSubset (0: the last policy pass was PolicyQ)
  // Priors (prior_scale > 0): parameters, a workspace for forwards without backward, one for
  // PolicyQ's (PolicyActionGrad goes through it), and scratch.
  std::vector<float> prior_params_, prior_q_, prior_d_actions_, target_per_critic_input_;
  std::unique_ptr<kernels::EnsembleWorkspace> prior_ws_, prior_policy_ws_;
  std::vector<float> loss_input_, target_input_, policy_input_;
  int loss_batch_ = 0, policy_batch_ = 0;
  bool has_grads_ = false;  // Backward ran since the last Step
  bool policy_shared_ = false;
};

}  // namespace pbac::agents
