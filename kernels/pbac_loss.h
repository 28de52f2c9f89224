// PBAC critic loss (spec algorithms.md §2.3) fused with its gradient dL/dq.
//
//   kernels::PbacLossConfig config;                     // γ 0.99, σ0² 1, clamp 1e-6
//   kernels::BootstrapMaskSource mask{{seed, core::StreamPurpose::kBootstrapMask, 0},
//                                     update_index, /*rate=*/0.05};
//   core::MatrixView<const float> q(q_data, K, B), y(y_data, K, B);
//   core::MatrixView<float> dq(dq_data, K, B);
//   kernels::PbacLossTerms t = kernels::PbacLossDrawnMask(q, y, mask, config, dq, {}, pool);
//   // t.loss, t.emp, t.kl_term, t.var_offset; dq now holds dL/dq
//
// Contract:
// - q, y, dq and every mask are K×B row-major: row k is critic k, B contiguous values. K >= 2
//   (the ensemble variance divides by K−1), K <= kPbacLossMaxCritics, B >= 1. dq is overwritten;
//   it must not alias q or y.
// - With ȳ_b = mean_k y_kb (unmasked), M_b = mean_k m_kb q_kb,
//   v_b = Σ_k (m_kb q_kb − M_b)² / (K−1), σ²_b = max(v_b, c), ℓ_b = log σ²_b:
//     emp        = (1/KB) Σ m (q − y)²
//     kl_term    = (1/B) Σ_b [ −½ ℓ_b + (1/(2σ0²)) (1/K) Σ_k m (q − ȳ)² ]
//     var_offset = −γ² (1/B) Σ_b ℓ_b
//     loss       = emp + [config.kl_term] kl_term + [config.var_offset] var_offset
//   where [s] x is x when the switch s is true and is left out of the sum when it is false
//   (the sum is formed left to right, enabled terms only: with both switches true it is
//   (emp + kl_term) + var_offset). The reported emp, kl_term and var_offset always hold each
//   term's value as defined above, whatever the switches; only `loss` and dq depend on them.
//   dq is the exact gradient of that loss (kernels.md): a disabled term contributes nothing to
//   dq (never a NaN or inf either: its coefficients are exactly 0 and everything they multiply
//   is finite for finite q and y). The log-variance terms pass gradient where v_b >= c
//   (torch.clamp's convention) and none where the clamp is active (v_b < c).
// - Explicit masks: uint8, any non-zero value counts as 1.
// - Drawn masks: m_kb = 1[U_kb >= rate] with U_kb = core::BitsToUnitDouble(word b % 4 of
//   core::RandomBlock(key, {update_index, k, b / 4, 0})). A mask bit depends only on (key,
//   update, critic, sample), never on the thread count, the chunking or B.
// - Determinism: columns are processed in fixed chunks that depend on K and B only; the scalar
//   terms are per-chunk partials (double) summed in chunk order. Results are byte-identical for
//   any ThreadPool size and equal to the pool-less overload.
// - Arithmetic: fp32 inputs and dq, every intermediate in double. No allocation.
// - The scalar oracle is kernels/ref/pbac_loss_ref.h (double in, double out).
#pragma once

#include <cstdint>

#include "core/parallel.h"
#include "core/rng.h"
#include "core/tensor_view.h"

namespace pbac::kernels {

// Largest ensemble the fused kernel accepts (a K×tile mask tile lives on the stack).
inline constexpr int64_t kPbacLossMaxCritics = 1024;

struct PbacLossConfig {
  double gamma = 0.99;           // γ inside the loss (var_offset)
  double prior_variance = 1.0;   // σ0²
  double variance_clamp = 1e-6;  // c, the lower clamp on the ensemble variance
  // Ablations of the loss (issue #21): false leaves that term out of `loss` and out of dq;
  // PbacLossTerms still reports its value as computed (see the contract above).
  bool kl_term = true;
  bool var_offset = true;
};

// Where a drawn bootstrap mask comes from. rate = κ, the probability that an entry is masked out.
struct BootstrapMaskSource {
  core::StreamKey key;        // e.g. {seed, kBootstrapMask, network id}
  uint64_t update_index = 0;  // the gradient step: a fresh mask per update
  double rate = 0.05;         // κ
};

struct PbacLossTerms {
  double loss = 0.0;  // the sum of the enabled terms only
  double emp = 0.0;   // each term's value, whether enabled or not
  double kl_term = 0.0;
  double var_offset = 0.0;
  int64_t num_clamped = 0;  // columns b with v_b < c (diagnostic)
};

// Explicit mask [K×B].
PbacLossTerms PbacLoss(core::MatrixView<const float> q, core::MatrixView<const float> y,
                       core::MatrixView<const uint8_t> mask, const PbacLossConfig& config,
                       core::MatrixView<float> dq);
PbacLossTerms PbacLoss(core::MatrixView<const float> q, core::MatrixView<const float> y,
                       core::MatrixView<const uint8_t> mask, const PbacLossConfig& config,
                       core::MatrixView<float> dq, core::ThreadPool& pool);

// Mask drawn inside the kernel. mask_out, if non-empty (data != nullptr), receives the mask
// [K×B] (0/1) for logging and tests.
PbacLossTerms PbacLossDrawnMask(core::MatrixView<const float> q, core::MatrixView<const float> y,
                                const BootstrapMaskSource& mask, const PbacLossConfig& config,
                                core::MatrixView<float> dq, core::MatrixView<uint8_t> mask_out);
PbacLossTerms PbacLossDrawnMask(core::MatrixView<const float> q, core::MatrixView<const float> y,
                                const BootstrapMaskSource& mask, const PbacLossConfig& config,
                                core::MatrixView<float> dq, core::MatrixView<uint8_t> mask_out,
                                core::ThreadPool& pool);

// The mask PbacLossDrawnMask uses, on its own: mask is K×B, K = mask.rows, B = mask.cols.
void DrawBootstrapMask(const BootstrapMaskSource& source, core::MatrixView<uint8_t> mask);

}  // namespace pbac::kernels
