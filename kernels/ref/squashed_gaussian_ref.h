// Double-precision reference for the squashed-Gaussian head and the α loss: the test oracle.
//
//   kernels::ref::SquashedGaussianForward(shape, mlp_out, eps, u, a, log_pi);   // all double
//
// Same layouts and contract as kernels/squashed_gaussian.h, written from the spec's formulas
// literally (std::tanh, softplus via log1p, 1 − tanh² u, the design's closed-form gradients).
// u is required here. Not for hot paths.
#pragma once

#include <cstdint>
#include <span>

#include "kernels/squashed_gaussian.h"

namespace pbac::kernels::ref {

void SquashedGaussianForward(const SquashedGaussianShape& shape, std::span<const double> mlp_out,
                             std::span<const double> eps, std::span<double> u,
                             std::span<double> a, std::span<double> log_pi);

void SquashedGaussianBackward(const SquashedGaussianShape& shape, std::span<const double> mlp_out,
                              std::span<const double> eps, std::span<const double> u,
                              std::span<const double> d_a, std::span<const double> d_log_pi,
                              std::span<double> d_mlp_out);

void SquashedGaussianMeanAction(const SquashedGaussianShape& shape,
                                std::span<const double> mlp_out, std::span<double> a);
void SquashedGaussianHeadMeanAction(const SquashedGaussianShape& shape,
                                    std::span<const double> mlp_out, std::span<double> a);

AlphaLossResult AlphaLoss(double log_alpha, std::span<const double> log_pi,
                          double target_entropy);

}  // namespace pbac::kernels::ref
