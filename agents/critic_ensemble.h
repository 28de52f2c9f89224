// K critics Q_k(s, a) with target copies, one Adam state and the workspaces of an update.
//
//   agents::CriticEnsemble critics({.num_critics = 10, ...}, obs_dim, act_dim, batch, init_rng);
//   critics.TargetQ(pool, next_obs, next_action, q_next);      // [K x B], target networks
//   critics.TargetQSubset(pool, next_obs, next_action, ids, 2, q);  // [2 x B], members ids
//   critics.ForwardForLoss(pool, obs, action, q);              // [K x B], online, cached
//   critics.Backward(pool, dq);                                // dL/dq -> parameter gradients
//   critics.Step(pool);                                        // one Adam step on them
//   critics.PolicyQPerCritic(pool, obs, head_actions,          // member k at its own action,
//       kernels::MemberRowLayout::RowMajor(K, A), q_pi);       // read where the actor put it
//   critics.PolicyActionGrad(pool, dq_pi, d_head_actions);     // dQ/da for the actor loss
//   critics.UpdateTargets(pool, tau);                          // Polyak
//
// With outputs = O > 1 (BEN), every q and dq above is [K x B x O] instead of [K x B].
// All K critics live in one kernels::EnsembleMlp (one fused pass, no per-critic loop). A
// critic's input is [s, a] (state first), read as the two matrices the caller holds
// (kernels::StateActionInput): no (s, a) rows are built, and K critics at their own actions
// read one copy of the states. Per-critic actions are read, and their gradients written back,
// through a kernels::MemberRowLayout of the caller's buffer (critic k reads block
// Offset(k, b)), so an algorithm hands its actor's output over as it is. The states and
// actions given to ForwardForLoss must stay unchanged until Backward, which reads them again.
// Buffers are sized for `max_batch` rows at construction; nothing allocates afterwards. Not
// thread-safe: one update at a time, using the pool for the kernels.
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
};

class CriticEnsemble {
 public:
  // Online parameters from `init_rng`; targets copied, or drawn from `init_rng` afterwards
  // (TargetInit::kIndependent, the PAC/ADR quirk).
  CriticEnsemble(const CriticEnsembleConfig& config, int obs_dim, int act_dim, int max_batch,
                 core::RngStream& init_rng);
  // The bytes the constructor allocates (parameters, targets, gradients, Adam state, priors,
  // workspaces, scratch), without allocating them: the memory estimate before a run starts.
  static int64_t BytesNeeded(const CriticEnsembleConfig& config, int obs_dim, int act_dim,
                             int max_batch);

  int num_critics() const { return config_.num_critics; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  const kernels::EnsembleMlp& mlp() const { return mlp_; }

  // Target networks at (s', a'): q_next [K x B].
  void TargetQ(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
               core::MatrixView<const float> next_action, float* q_next);
  // Target network k at (s'_b, a'_kb), a'_kb read through `layout`.
  void TargetQPerCritic(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
                        const float* next_actions, const kernels::MemberRowLayout& layout,
                        float* q_next);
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

  // Every member at (s_b, a_b), actions [B x A]: q [K x B], cached for PolicyActionGrad.
  void PolicyQ(core::ThreadPool& pool, core::MatrixView<const float> obs, const float* actions,
               float* q);
  // Member k at (s_b, a_kb), a_kb read through `layout`: q [K x B], cached for PolicyActionGrad.
  void PolicyQPerCritic(core::ThreadPool& pool, core::MatrixView<const float> obs,
                        const float* actions, const kernels::MemberRowLayout& layout, float* q);
  // Only online members `members[0..count)` (count <= max_target_subset) at the shared actions
  // [B x A]: q [count x B], cached for PolicyActionGrad (whose dq is then [count x B]). TD3's
  // first critic, BEN's deterministic member: the others are not evaluated.
  void PolicyQSubset(core::ThreadPool& pool, core::MatrixView<const float> obs,
                     const float* actions, const int* members, int count, float* q);
  // d(Σ dq ⊙ Q)/da after PolicyQ: [B x A], summed over the critics. After PolicyQPerCritic:
  // written through its layout, every action slot overwritten, a member's slot the sum of its
  // critics' gradients in critic order. No parameter gradients are computed (the actor step
  // does not change the critics).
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
  // The states' rows, after checking their shape.
  int BatchOf(core::MatrixView<const float> obs) const;
  // The members' inputs [s_b, a] with the actions read through `actions_layout`.
  kernels::EnsembleInput Input(core::MatrixView<const float> obs, const float* actions,
                               const kernels::MemberRowLayout& actions_layout) const;
  kernels::EnsembleInput SharedActionInput(core::MatrixView<const float> obs,
                                           const float* actions) const {
    return Input(obs, actions, kernels::MemberRowLayout::Shared(act_dim_));
  }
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
  std::vector<float> prior_params_, prior_q_, prior_d_actions_;
  std::unique_ptr<kernels::EnsembleWorkspace> prior_ws_, prior_policy_ws_;
  std::vector<float> policy_d_actions_;  // PolicyActionGrad's per-critic [K x B x A], then scattered
  // The inputs of the last ForwardForLoss and policy pass (batch_size 0: none since the last
  // Backward / PolicyActionGrad).
  kernels::EnsembleInput loss_input_, policy_input_;
  bool has_grads_ = false;  // Backward ran since the last Step
};

}  // namespace pbac::agents
