// Scalar reference for the PBAC critic loss (spec algorithms.md §2.3): the test oracle.
//
//   std::vector<double> dq(K * B);
//   kernels::PbacLossTerms t = kernels::ref::PbacLoss(q, y, mask, K, B, config, dq);
//
// Straightforward loops in double, written from the spec's formulas term by term (separately
// from the fused kernel in kernels/pbac_loss.cc). q, y, mask and dq are K×B row-major (row k =
// critic k); mask entries are 0/1 (non-zero = 1). config.kl_term / config.var_offset as in
// kernels/pbac_loss.h: a disabled term is left out of `loss` and of dq and still reported.
// Allocates; not for hot paths.
#pragma once

#include <cstdint>
#include <span>

#include "kernels/pbac_loss.h"

namespace pbac::kernels::ref {

PbacLossTerms PbacLoss(std::span<const double> q, std::span<const double> y,
                       std::span<const uint8_t> mask, int64_t num_critics, int64_t batch,
                       const PbacLossConfig& config, std::span<double> dq);

// The drawn mask of kernels::PbacLossDrawnMask, one RandomBlock per entry: m_kb =
// 1[BitsToUnitDouble(RandomBlock(key, {update, k, b / 4, 0})[b % 4]) >= rate].
void DrawBootstrapMask(const BootstrapMaskSource& source, int64_t num_critics, int64_t batch,
                       std::span<uint8_t> mask);

}  // namespace pbac::kernels::ref
