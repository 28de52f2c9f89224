// Multi-head squashed-Gaussian actor output (spec algorithms.md §1.2a) and the α loss (§2.5).
//
//   kernels::SquashedGaussianShape shape{B, H, A};
//   kernels::FillStandardNormal(noise_key, update_index, B, H * A, eps);  // ε [B×H×A]
//   kernels::SquashedGaussianForward(shape, mlp_out, eps, u, a, log_pi);  // training sample
//   ... dL/da from the critic, dL/dlogπ = α/(KB) ...
//   kernels::SquashedGaussianBackward(shape, mlp_out, eps, u, d_a, d_log_pi, d_mlp_out);
//   kernels::SquashedGaussianHeadMeanAction(shape, mlp_out, eval_action);  // [B×A]
//
// Contract:
// - mlp_out is the actor MLP output, B rows of H·2A floats, row-major; unit h·2A + j of a row is
//   μ_hj for j < A and log σ_h(j−A) for A <= j < 2A. d_mlp_out has the same layout.
// - eps, u, a, d_a are [B×H×A] (index (b·H + h)·A + j); log_pi, d_log_pi are [B×H].
// - log σ is clamped to [kLogStdMin, kLogStdMax] (torch.clamp: gradient passes where
//   min <= log σ <= max, zero outside); σ = exp(clamped log σ); u = μ + σ ε; a = tanh(u);
//   log π = Σ_j [−½ε² − log σ − ½log 2π − 2(log 2 − u − softplus(−2u))], the pre-tanh u exact
//   (no stability constant, no clipping). Evaluated as the stable, equal form
//   −½ε² − log σ − ½log 2π − 2 log 2 + 2|u| + 2 log(1 + e^{−2|u|}).
// - Backward holds ε fixed (reparameterization): dμ = g_a (1 − a²) + 2 g_π a and
//   dlog σ = g_a (1 − a²) σ ε + g_π (2 a σ ε − 1) (0 where the clamp is active), with
//   1 − a² computed from u without cancellation. Either gradient input may be empty (= zero).
//   d_mlp_out is overwritten.
// - Elementwise: every output element depends only on its own inputs, so results are
//   byte-identical with or without a ThreadPool, for any thread count (fixed row chunks).
// - fp32 in and out. Forward: σ and u in fp32 (as torch), tanh u and the log π terms in double,
//   summed over j in double. Backward: fp32. No allocation.
// - The double-precision oracle is kernels/ref/squashed_gaussian_ref.h.
#pragma once

#include <cstdint>
#include <span>

#include "core/parallel.h"
#include "core/rng.h"

namespace pbac::kernels {

inline constexpr float kLogStdMin = -18.0f;
inline constexpr float kLogStdMax = 4.6f;

struct SquashedGaussianShape {
  int64_t batch = 0;       // B
  int64_t heads = 1;       // H
  int64_t action_dim = 0;  // A
  int64_t out_cols() const { return heads * 2 * action_dim; }
  int64_t out_size() const { return batch * out_cols(); }
  int64_t action_size() const { return batch * heads * action_dim; }
  int64_t log_pi_size() const { return batch * heads; }
};

// Training-mode sample: a = tanh(μ + σ ε), u (the pre-tanh value, for the backward; may be
// empty) and log π.
void SquashedGaussianForward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                             std::span<const float> eps, std::span<float> u, std::span<float> a,
                             std::span<float> log_pi);
void SquashedGaussianForward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                             std::span<const float> eps, std::span<float> u, std::span<float> a,
                             std::span<float> log_pi, core::ThreadPool& pool);

// dL/d(mlp_out) from dL/da and dL/dlogπ (either may be empty). u is the forward's output.
void SquashedGaussianBackward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                              std::span<const float> eps, std::span<const float> u,
                              std::span<const float> d_a, std::span<const float> d_log_pi,
                              std::span<float> d_mlp_out);
void SquashedGaussianBackward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                              std::span<const float> eps, std::span<const float> u,
                              std::span<const float> d_a, std::span<const float> d_log_pi,
                              std::span<float> d_mlp_out, core::ThreadPool& pool);

// Deterministic action of every head: a = tanh(μ) [B×H×A].
void SquashedGaussianMeanAction(const SquashedGaussianShape& shape,
                                std::span<const float> mlp_out, std::span<float> a);
// Evaluation action: (1/H) Σ_h tanh(μ_h) [B×A] (sum in double, heads in order).
void SquashedGaussianHeadMeanAction(const SquashedGaussianShape& shape,
                                    std::span<const float> mlp_out, std::span<float> a);

// Standard normal noise.
// Sequential: out[i] = float(rng.Normal()) for i in order (one consumer, e.g. acting).
void FillStandardNormal(core::RngStream& rng, std::span<float> out);
// Coordinate-addressed: out is rows × cols row-major; the 4 values out[r][4g .. 4g+3] come from
// core::RandomBlock(key, {draw_index, r, g, 0}) by two Box-Muller transforms (words 0,1 and
// 2,3; u1 = ((w >> 11) + 1)·2^−53, u2 = BitsToUnitDouble(w); r cos θ first, then r sin θ).
// Each value depends only on (key, draw_index, r, column), so any split over rows gives the same
// numbers. For actor noise: rows = B, cols = H·A.
// With a pool, rows are filled in parallel (same numbers: each depends only on its address).
void FillStandardNormal(const core::StreamKey& key, uint64_t draw_index, int64_t rows,
                        int64_t cols, std::span<float> out, core::ThreadPool* pool = nullptr);

// α loss (§2.5): L_α = −mean_i[exp(log α)·(log π_i + H̄)] with log π detached (sum in double, in
// order); its gradient wrt log α equals L_α.
struct AlphaLossResult {
  double loss = 0.0;
  double d_log_alpha = 0.0;
};
AlphaLossResult AlphaLoss(double log_alpha, std::span<const float> log_pi, double target_entropy);

}  // namespace pbac::kernels
