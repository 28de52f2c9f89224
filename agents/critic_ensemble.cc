#include "agents/critic_ensemble.h"

#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"

namespace pbac::agents {

CriticEnsemble::CriticEnsemble(const CriticEnsembleConfig& config, int obs_dim, int act_dim,
                               int max_batch, core::RngStream& init_rng)
    : config_(config),
      obs_dim_(obs_dim),
      act_dim_(act_dim),
      max_batch_(max_batch),
      mlp_(config.network.Shape(config.num_critics, obs_dim + act_dim, config.outputs)),
      params_(mlp_.num_params()),
      target_params_(mlp_.num_params()),
      grads_(mlp_.num_params()),
      adam_(kernels::MakeAdamState(mlp_.num_params())),
      loss_ws_(mlp_, max_batch),
      target_ws_(mlp_, max_batch),
      policy_ws_(mlp_, max_batch),
      policy_d_actions_(static_cast<size_t>(config.num_critics) * max_batch * act_dim) {
  PBAC_CHECK(config.max_target_subset >= 0, "max_target_subset {}", config.max_target_subset);
  for (int n = 1; n <= config.max_target_subset; ++n) {
    subset_mlps_.emplace_back(kernels::SubsetShape(mlp_.shape(), n));
  }
  for (const kernels::EnsembleMlp& m : subset_mlps_) {
    subset_ws_.emplace_back(m, max_batch);
    policy_subset_ws_.emplace_back(m, max_batch);
  }
  if (!subset_mlps_.empty()) {
    subset_params_.resize(subset_mlps_.back().num_params());
    policy_subset_params_.resize(subset_params_.size());
  }
  mlp_.InitParameters(params_.data(), init_rng);
  if (config.target_init == TargetInit::kCopy) {
    target_params_ = params_;
  } else {
    mlp_.InitParameters(target_params_.data(), init_rng);
  }
  PBAC_CHECK(config.prior_scale >= 0, "prior_scale {}", config.prior_scale);
  if (config.prior_scale > 0) {
    prior_params_.resize(mlp_.num_params());
    mlp_.InitParameters(prior_params_.data(), init_rng);
    prior_ws_ = std::make_unique<kernels::EnsembleWorkspace>(mlp_, max_batch);
    prior_policy_ws_ = std::make_unique<kernels::EnsembleWorkspace>(mlp_, max_batch);
    prior_q_.resize(static_cast<size_t>(config.num_critics) * max_batch * config.outputs);
    prior_d_actions_.resize(static_cast<size_t>(config.num_critics) * max_batch * act_dim);
  }
}

int64_t CriticEnsemble::BytesNeeded(const CriticEnsembleConfig& config, int obs_dim, int act_dim,
                                    int max_batch) {
  // Mirrors the constructor's allocations, in its order.
  const kernels::EnsembleMlpShape shape =
      config.network.Shape(config.num_critics, obs_dim + act_dim, config.outputs);
  const int64_t params = shape.NumParams();
  const int64_t workspace = kernels::EnsembleWorkspace::BytesNeeded(shape, max_batch);
  // params, target, grads, m, v; PolicyActionGrad's per-critic gradients
  int64_t floats = 5 * params + int64_t{config.num_critics} * max_batch * act_dim;
  int64_t bytes = 3 * workspace;
  for (int n = 1; n <= config.max_target_subset; ++n) {
    bytes += 2 * kernels::EnsembleWorkspace::BytesNeeded(kernels::SubsetShape(shape, n), max_batch);
  }
  if (config.max_target_subset > 0) {
    floats += 2 * kernels::SubsetShape(shape, config.max_target_subset).NumParams();
  }
  if (config.prior_scale > 0) {
    floats += params + int64_t{config.num_critics} * max_batch * (config.outputs + act_dim);
    bytes += 2 * workspace;
  }
  return bytes + static_cast<int64_t>(sizeof(float)) * floats;
}

void CriticEnsemble::AddPrior(core::ThreadPool& pool, const kernels::EnsembleInput& x, float* q,
                              kernels::EnsembleWorkspace* ws) {
  if (prior_params_.empty()) return;
  mlp_.Forward(prior_params_.data(), x, prior_q_.data(), ws, pool);
  const float beta = static_cast<float>(config_.prior_scale);
  const int64_t n = int64_t{config_.num_critics} * x.batch_size * config_.outputs;
  for (int64_t i = 0; i < n; ++i) q[i] += beta * prior_q_[i];
}

int CriticEnsemble::BatchOf(core::MatrixView<const float> obs) const {
  PBAC_CHECK(obs.cols == obs_dim_ && obs.rows >= 1 && obs.rows <= max_batch_,
             "critic input {}x{}, expected up to {} rows of {}", obs.rows, obs.cols, max_batch_,
             obs_dim_);
  return static_cast<int>(obs.rows);
}

kernels::EnsembleInput CriticEnsemble::Input(core::MatrixView<const float> obs,
                                             const float* actions,
                                             const kernels::MemberRowLayout& actions_layout) const {
  return kernels::StateActionInput(obs.data, obs_dim_, actions, actions_layout, BatchOf(obs));
}

void CriticEnsemble::TargetQ(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
                             core::MatrixView<const float> next_action, float* q_next) {
  const kernels::EnsembleInput x = SharedActionInput(next_obs, next_action.data);
  mlp_.Forward(target_params_.data(), x, q_next, &target_ws_, pool);
  AddPrior(pool, x, q_next, prior_ws_.get());
}

void CriticEnsemble::TargetQPerCritic(core::ThreadPool& pool,
                                      core::MatrixView<const float> next_obs,
                                      const float* next_actions,
                                      const kernels::MemberRowLayout& layout, float* q_next) {
  const kernels::EnsembleInput x = Input(next_obs, next_actions, layout);
  mlp_.Forward(target_params_.data(), x, q_next, &target_ws_, pool);
  AddPrior(pool, x, q_next, prior_ws_.get());
}

void CriticEnsemble::TargetQSubset(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
                                   core::MatrixView<const float> next_action, const int* members,
                                   int count, float* q_next) {
  PBAC_CHECK(count >= 1 && count <= config_.max_target_subset,
             "TargetQSubset of {} members, configured for up to {}", count,
             config_.max_target_subset);
  const kernels::EnsembleInput x = SharedActionInput(next_obs, next_action.data);
  kernels::GatherMembers(mlp_.shape(), target_params_.data(), members, count,
                         subset_params_.data());
  subset_mlps_[count - 1].Forward(subset_params_.data(), x, q_next, &subset_ws_[count - 1], pool);
}

void CriticEnsemble::ForwardForLoss(core::ThreadPool& pool, core::MatrixView<const float> obs,
                                    core::MatrixView<const float> action, float* q) {
  loss_input_ = SharedActionInput(obs, action.data);
  mlp_.Forward(params_.data(), loss_input_, q, &loss_ws_, pool);
  AddPrior(pool, loss_input_, q, prior_ws_.get());  // the prior is frozen: no cache for Backward
}

void CriticEnsemble::Backward(core::ThreadPool& pool, const float* dq) {
  PBAC_CHECK(loss_input_.batch_size > 0, "Backward without ForwardForLoss");
  mlp_.Backward(params_.data(), loss_input_, loss_ws_, dq, grads_.data(), {}, nullptr, pool);
  loss_input_ = {};
  has_grads_ = true;
}

void CriticEnsemble::Step(core::ThreadPool& pool) {
  PBAC_CHECK(has_grads_, "Step without Backward");
  kernels::AdamStep(config_.adam, adam_, params_, grads_, pool);
  has_grads_ = false;
}

void CriticEnsemble::PolicyQ(core::ThreadPool& pool, core::MatrixView<const float> obs,
                             const float* actions, float* q) {
  policy_input_ = SharedActionInput(obs, actions);
  policy_subset_ = 0;
  mlp_.Forward(params_.data(), policy_input_, q, &policy_ws_, pool);
  AddPrior(pool, policy_input_, q, prior_policy_ws_.get());
}

void CriticEnsemble::PolicyQPerCritic(core::ThreadPool& pool, core::MatrixView<const float> obs,
                                      const float* actions,
                                      const kernels::MemberRowLayout& layout, float* q) {
  policy_input_ = Input(obs, actions, layout);
  policy_subset_ = 0;
  mlp_.Forward(params_.data(), policy_input_, q, &policy_ws_, pool);
  AddPrior(pool, policy_input_, q, prior_policy_ws_.get());
}

void CriticEnsemble::PolicyQSubset(core::ThreadPool& pool, core::MatrixView<const float> obs,
                                   const float* actions, const int* members, int count,
                                   float* q) {
  PBAC_CHECK(count >= 1 && count <= config_.max_target_subset && prior_params_.empty(),
             "PolicyQSubset of {} members, configured for up to {} (and no priors)", count,
             config_.max_target_subset);
  policy_input_ = SharedActionInput(obs, actions);
  policy_subset_ = count;
  kernels::GatherMembers(mlp_.shape(), params_.data(), members, count,
                         policy_subset_params_.data());
  subset_mlps_[count - 1].Forward(policy_subset_params_.data(), policy_input_, q,
                                  &policy_subset_ws_[count - 1], pool);
}

void CriticEnsemble::PolicyActionGrad(core::ThreadPool& pool, const float* dq, float* d_actions) {
  PBAC_CHECK(policy_input_.batch_size > 0, "PolicyActionGrad without PolicyQ");
  const kernels::InputGradRange action_cols{obs_dim_, obs_dim_ + act_dim_};
  if (policy_subset_ > 0) {
    const int n = policy_subset_;
    subset_mlps_[n - 1].Backward(policy_subset_params_.data(), policy_input_,
                                 policy_subset_ws_[n - 1], dq, nullptr, action_cols, d_actions,
                                 pool);
    policy_input_ = {};
    policy_subset_ = 0;
    return;
  }
  const kernels::MemberRowLayout& layout = policy_input_.action_rows;
  const bool shared = kernels::InputGradientIsShared(policy_input_);
  const int batch = policy_input_.batch_size;
  // Per critic, the kernel's [K x B x A] goes to scratch and then through the layout.
  float* d = shared ? d_actions : policy_d_actions_.data();
  mlp_.Backward(params_.data(), policy_input_, policy_ws_, dq, /*d_params=*/nullptr, action_cols,
                d, pool);
  if (!prior_params_.empty()) {  // d(β p)/da = β dp/da
    mlp_.Backward(prior_params_.data(), policy_input_, *prior_policy_ws_, dq, nullptr,
                  action_cols, prior_d_actions_.data(), pool);
    const int64_t n = int64_t{shared ? 1 : config_.num_critics} * batch * act_dim_;
    const float beta = static_cast<float>(config_.prior_scale);
    for (int64_t i = 0; i < n; ++i) d[i] += beta * prior_d_actions_[i];
  }
  if (!shared) {
    for (int c = 0; c < config_.num_critics; ++c) {
      const bool first_of_member = c % layout.members_per_block == 0;
      for (int64_t b = 0; b < batch; ++b) {
        const float* src = d + (int64_t{c} * batch + b) * act_dim_;
        float* dst = d_actions + layout.Offset(c, b);
        for (int j = 0; j < act_dim_; ++j) dst[j] = first_of_member ? src[j] : dst[j] + src[j];
      }
    }
  }
  policy_input_ = {};
}

void CriticEnsemble::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  core::AddArray(w, SectionName(prefix, "params"), std::span<const float>(params_));
  core::AddArray(w, SectionName(prefix, "target"), std::span<const float>(target_params_));
  SaveAdam(w, prefix, adam_);
}

void CriticEnsemble::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  core::ReadArray(r, SectionName(prefix, "params"), std::span<float>(params_));
  core::ReadArray(r, SectionName(prefix, "target"), std::span<float>(target_params_));
  LoadAdam(r, prefix, adam_);
}

void CriticEnsemble::UpdateTargets(core::ThreadPool& pool, double tau) {
  kernels::PolyakUpdate(tau, params_, target_params_, pool);
}

}  // namespace pbac::agents
