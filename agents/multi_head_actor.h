// The multi-head actor (algorithms.md §1.2): one MLP(S -> H·2A) for soft squashed-Gaussian heads
// or MLP(S -> H·A) for deterministic tanh heads; all hidden layers are shared, the last Linear
// is split into H heads (unit h·2A + j, resp. h·A + j).
//
//   agents::MultiHeadActor actor(config, obs_dim, act_dim, /*max_batch=*/256, init_rng);
//   actor.Forward(pool, obs);                                  // all heads, cached
//   actor.SampleAllHeads(pool, eps, a, log_pi);                // a [B x H x A], log π [B x H]
//   actor.Backward(pool, d_a, d_log_pi);                       // -> parameter gradients
//   actor.Step(pool);                                          // one Adam step on them
//   actor.Forward(pool, obs); actor.SampleRowHeads(heads, eps, a, log_pi);  // one head per row
//
// Soft heads: a = tanh(μ + σ ε), log σ clamped to [-18, 4.6] (kernels/squashed_gaussian.h).
// Deterministic heads (PAC): a = clamp(tanh(o), ±0.9999), log π = 0, no noise (the clamp is
// configurable). With a target (TD3): ForwardTarget evaluates the Polyak copy instead, for
// SampleRowHeads / HeadMeans only.
// Buffers are sized for max_batch rows at construction; nothing allocates afterwards.
#pragma once

#include <span>
#include <string_view>
#include <vector>

#include "agents/network_config.h"
#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "core/tensor_view.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/optimizers.h"

namespace pbac::agents {

enum class ActorKind { kSoft, kDeterministic };

struct ActorConfig {
  int num_members = 1;  // independent networks (SUNRISE's ensemble); heads share one trunk
  int num_heads = 10;
  NetworkConfig network;
  kernels::AdamConfig adam;
  ActorKind kind = ActorKind::kSoft;
  // Deterministic heads: a = clamp(tanh(o), ±deterministic_clamp); PAC's 0.9999, 1 for a plain
  // tanh (ObjectRL's TD3 actor).
  float deterministic_clamp = 0.9999f;
  bool with_target = false;  // a Polyak target copy (TD3), read by ForwardTarget
};

class MultiHeadActor {
 public:
  MultiHeadActor(const ActorConfig& config, int obs_dim, int act_dim, int max_batch,
                 core::RngStream& init_rng);
  // The bytes the constructor allocates, without allocating them (the memory estimate).
  static int64_t BytesNeeded(const ActorConfig& config, int obs_dim, int act_dim, int max_batch);

  int num_members() const { return config_.num_members; }
  int num_heads() const { return config_.num_heads; }
  int act_dim() const { return act_dim_; }
  ActorKind kind() const { return config_.kind; }
  int outputs_per_head() const { return config_.kind == ActorKind::kSoft ? 2 * act_dim_ : act_dim_; }
  const kernels::EnsembleMlp& mlp() const { return mlp_; }

  // All heads' raw outputs for obs [B x S], kept for the following calls.
  void Forward(core::ThreadPool& pool, core::MatrixView<const float> obs);
  // The same with the target parameters (with_target); SampleAllHeads and Backward refuse to
  // follow it.
  void ForwardTarget(core::ThreadPool& pool, core::MatrixView<const float> obs);
  // target ← (1 − τ) target + τ online (with_target).
  void UpdateTarget(core::ThreadPool& pool, double tau);

  // After Forward. eps [B x H x A] (ignored for deterministic heads); a [B x H x A];
  // log_pi [B x H] (zeros for deterministic heads, which also take null). Keeps what Backward
  // needs. With M members every array has a leading member axis: [M x B x H x A], [M x B x H].
  void SampleAllHeads(core::ThreadPool& pool, const float* eps, float* a, float* log_pi);
  // dL/da [B x H x A], dL/dlogπ [B x H] (may be null) after SampleAllHeads -> parameter
  // gradients (overwritten, not added).
  void Backward(core::ThreadPool& pool, const float* d_a, const float* d_log_pi);
  // One Adam step with the gradients of the last Backward.
  void Step(core::ThreadPool& pool);

  // After Forward (one member): row b acts with head heads[b]. eps [B x A] (soft); a [B x A];
  // log_pi [B] (may be null). No cache is kept for a backward.
  void SampleRowHeads(const int* heads, const float* eps, float* a, float* log_pi);
  // After Forward: the deterministic action of every head, tanh(μ_h) (soft) or the clamped
  // tanh (deterministic): [B x H x A] ([M x B x H x A] with M members).
  void HeadMeans(float* a) const;

  std::span<float> params() { return params_; }
  std::span<const float> params() const { return params_; }
  std::span<float> target_params() { return target_params_; }  // empty without a target
  std::span<const float> target_params() const { return target_params_; }
  kernels::AdamState& adam_state() { return adam_; }

  // Checkpoint sections prefix.{params, adam.*} and prefix.target with a target
  // (agents/state_io.h).
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  ActorConfig config_;
  int obs_dim_, act_dim_, max_batch_;
  kernels::EnsembleMlp mlp_;
  std::vector<float> params_, target_params_, grads_;
  kernels::AdamState adam_;
  kernels::EnsembleWorkspace ws_;
  core::MatrixView<const float> obs_;      // input of the last Forward (caller-owned)
  std::vector<float> out_, d_out_;         // [B x H·per_head]
  std::vector<float> eps_, u_;             // [B x H x A] of the last SampleAllHeads
  std::vector<float> row_out_, row_u_, row_log_pi_;  // SampleRowHeads scratch
  int batch_ = 0;
  int rows() const { return batch_ * config_.num_members; }  // sampled rows of the last forward
  bool sampled_all_ = false;
  bool from_target_ = false;  // the last forward used the target parameters
  bool has_grads_ = false;  // Backward ran since the last Step
};

}  // namespace pbac::agents
