#include "agents/multi_head_actor.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "agents/state_io.h"
#include "core/error.h"
#include "kernels/squashed_gaussian.h"

namespace pbac::agents {
namespace {

float ClampedTanh(float o, float clamp) { return std::clamp(std::tanh(o), -clamp, clamp); }

kernels::EnsembleMlpShape ActorShape(const ActorConfig& config, int obs_dim, int act_dim) {
  const int per_head = config.kind == ActorKind::kSoft ? 2 * act_dim : act_dim;
  return config.network.Shape(config.num_members, obs_dim, config.num_heads * per_head);
}

}  // namespace

int64_t MultiHeadActor::BytesNeeded(const ActorConfig& config, int obs_dim, int act_dim,
                                    int max_batch) {
  // Mirrors the constructor's allocations.
  const kernels::EnsembleMlpShape shape = ActorShape(config, obs_dim, act_dim);
  const int64_t params = shape.NumParams();
  const int64_t rows = int64_t{max_batch} * config.num_members;
  const int64_t floats = (config.with_target ? 5 : 4) * params + 2 * rows * shape.out_dim +
                         2 * rows * config.num_heads * act_dim + int64_t{max_batch} * (3 * act_dim + 1);
  return kernels::EnsembleWorkspace::BytesNeeded(shape, max_batch) +
         static_cast<int64_t>(sizeof(float)) * floats;
}

MultiHeadActor::MultiHeadActor(const ActorConfig& config, int obs_dim, int act_dim, int max_batch,
                               core::RngStream& init_rng)
    : config_(config),
      obs_dim_(obs_dim),
      act_dim_(act_dim),
      max_batch_(max_batch),
      mlp_(ActorShape(config, obs_dim, act_dim)),
      params_(mlp_.num_params()),
      grads_(mlp_.num_params()),
      adam_(kernels::MakeAdamState(mlp_.num_params())),
      ws_(mlp_, max_batch),
      out_(static_cast<size_t>(max_batch) * config.num_members * mlp_.shape().out_dim),
      d_out_(out_.size()),
      eps_(static_cast<size_t>(max_batch) * config.num_members * config.num_heads * act_dim),
      u_(eps_.size()),
      row_out_(static_cast<size_t>(max_batch) * 2 * act_dim),
      row_u_(static_cast<size_t>(max_batch) * act_dim),
      row_log_pi_(max_batch) {
  PBAC_CHECK(config.deterministic_clamp > 0 && config.deterministic_clamp <= 1,
             "deterministic_clamp {}", config.deterministic_clamp);
  mlp_.InitParameters(params_.data(), init_rng);
  if (config.with_target) target_params_ = params_;
}

void MultiHeadActor::Forward(core::ThreadPool& pool, core::MatrixView<const float> obs) {
  PBAC_CHECK(obs.cols == obs_dim_ && obs.rows >= 1 && obs.rows <= max_batch_,
             "actor input {}x{}, expected up to {} rows of {}", obs.rows, obs.cols, max_batch_,
             obs_dim_);
  obs_ = obs;
  batch_ = static_cast<int>(obs.rows);
  sampled_all_ = false;
  from_target_ = false;
  mlp_.Forward(params_.data(), kernels::SharedInput(obs.data, batch_), out_.data(), &ws_, pool);
}

void MultiHeadActor::ForwardTarget(core::ThreadPool& pool, core::MatrixView<const float> obs) {
  PBAC_CHECK(config_.with_target, "ForwardTarget of an actor without a target");
  PBAC_CHECK(obs.cols == obs_dim_ && obs.rows >= 1 && obs.rows <= max_batch_,
             "actor input {}x{}, expected up to {} rows of {}", obs.rows, obs.cols, max_batch_,
             obs_dim_);
  batch_ = static_cast<int>(obs.rows);
  sampled_all_ = false;
  from_target_ = true;
  mlp_.Forward(target_params_.data(), kernels::SharedInput(obs.data, batch_), out_.data(), &ws_,
               pool);
}

void MultiHeadActor::UpdateTarget(core::ThreadPool& pool, double tau) {
  PBAC_CHECK(config_.with_target, "UpdateTarget of an actor without a target");
  kernels::PolyakUpdate(tau, params_, target_params_, pool);
}

void MultiHeadActor::SampleAllHeads(core::ThreadPool& pool, const float* eps, float* a,
                                    float* log_pi) {
  PBAC_CHECK(batch_ > 0 && !from_target_, "SampleAllHeads needs Forward (online parameters)");
  const int64_t n = int64_t{rows()} * config_.num_heads * act_dim_;
  if (config_.kind == ActorKind::kSoft) {
    const kernels::SquashedGaussianShape shape{rows(), config_.num_heads, act_dim_};
    std::memcpy(eps_.data(), eps, sizeof(float) * n);
    kernels::SquashedGaussianForward(shape, {out_.data(), size_t(shape.out_size())},
                                     {eps_.data(), size_t(n)}, {u_.data(), size_t(n)},
                                     {a, size_t(n)}, {log_pi, size_t(shape.log_pi_size())}, pool);
  } else {
    for (int64_t i = 0; i < n; ++i) a[i] = ClampedTanh(out_[i], config_.deterministic_clamp);
    if (log_pi) std::fill(log_pi, log_pi + int64_t{rows()} * config_.num_heads, 0.0f);
  }
  sampled_all_ = true;
}

void MultiHeadActor::Backward(core::ThreadPool& pool, const float* d_a, const float* d_log_pi) {
  PBAC_CHECK(sampled_all_, "Backward needs SampleAllHeads after Forward");
  const int64_t n = int64_t{rows()} * config_.num_heads * act_dim_;
  if (config_.kind == ActorKind::kSoft) {
    const kernels::SquashedGaussianShape shape{rows(), config_.num_heads, act_dim_};
    const size_t n_log_pi = d_log_pi ? size_t(shape.log_pi_size()) : 0;
    kernels::SquashedGaussianBackward(shape, {out_.data(), size_t(shape.out_size())},
                                      {eps_.data(), size_t(n)}, {u_.data(), size_t(n)},
                                      {d_a, size_t(n)}, {d_log_pi, n_log_pi},
                                      {d_out_.data(), size_t(shape.out_size())}, pool);
  } else {
    // d/do clamp(tanh(o)) = 1 - tanh² inside the clamp, 0 where it is active.
    for (int64_t i = 0; i < n; ++i) {
      const float t = std::tanh(out_[i]);
      d_out_[i] = std::abs(t) < config_.deterministic_clamp ? d_a[i] * (1.0f - t * t) : 0.0f;
    }
  }
  mlp_.Backward(params_.data(), kernels::SharedInput(obs_.data, batch_), ws_, d_out_.data(),
                grads_.data(), {}, nullptr, pool);
  sampled_all_ = false;
  has_grads_ = true;
}

void MultiHeadActor::Step(core::ThreadPool& pool) {
  PBAC_CHECK(has_grads_, "Step without Backward");
  kernels::AdamStep(config_.adam, adam_, params_, grads_, pool);
  has_grads_ = false;
}

void MultiHeadActor::SampleRowHeads(const int* heads, const float* eps, float* a, float* log_pi) {
  PBAC_CHECK(batch_ > 0 && config_.num_members == 1,
             "SampleRowHeads needs a Forward of a single-member actor");
  const int per_head = outputs_per_head();
  const int64_t row_width = int64_t{config_.num_heads} * per_head;
  for (int b = 0; b < batch_; ++b) {
    PBAC_DCHECK(heads[b] >= 0 && heads[b] < config_.num_heads, "head {}", heads[b]);
    const float* src = &out_[b * row_width + int64_t{heads[b]} * per_head];
    if (config_.kind == ActorKind::kDeterministic) {
      for (int j = 0; j < act_dim_; ++j) a[b * act_dim_ + j] = ClampedTanh(src[j], config_.deterministic_clamp);
      if (log_pi) log_pi[b] = 0.0f;
    } else {
      std::memcpy(&row_out_[size_t(b) * per_head], src, sizeof(float) * per_head);
    }
  }
  if (config_.kind == ActorKind::kSoft) {
    const kernels::SquashedGaussianShape shape{batch_, 1, act_dim_};
    const size_t n = size_t(batch_) * act_dim_;
    kernels::SquashedGaussianForward(shape, {row_out_.data(), size_t(shape.out_size())},
                                     {eps, n}, {row_u_.data(), n}, {a, n},
                                     {log_pi ? log_pi : row_log_pi_.data(), size_t(batch_)});
  }
}

void MultiHeadActor::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  core::AddArray(w, SectionName(prefix, "params"), std::span<const float>(params_));
  if (config_.with_target) {
    core::AddArray(w, SectionName(prefix, "target"), std::span<const float>(target_params_));
  }
  SaveAdam(w, prefix, adam_);
}

void MultiHeadActor::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  core::ReadArray(r, SectionName(prefix, "params"), std::span<float>(params_));
  if (config_.with_target) {
    core::ReadArray(r, SectionName(prefix, "target"), std::span<float>(target_params_));
  }
  LoadAdam(r, prefix, adam_);
}

void MultiHeadActor::HeadMeans(float* a) const {
  PBAC_CHECK(batch_ > 0, "HeadMeans before Forward");
  const int64_t n = int64_t{rows()} * config_.num_heads * act_dim_;
  if (config_.kind == ActorKind::kSoft) {
    const kernels::SquashedGaussianShape shape{rows(), config_.num_heads, act_dim_};
    kernels::SquashedGaussianMeanAction(shape, {out_.data(), size_t(shape.out_size())},
                                        {a, size_t(n)});
    return;
  }
  for (int64_t i = 0; i < n; ++i) a[i] = ClampedTanh(out_[i], config_.deterministic_clamp);
}

}  // namespace pbac::agents
