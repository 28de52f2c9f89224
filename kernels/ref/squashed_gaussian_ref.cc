#include "kernels/ref/squashed_gaussian_ref.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/error.h"

namespace pbac::kernels::ref {
namespace {

double Softplus(double x) { return x > 0.0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); }

double ClampedLogStd(double x) {
  return std::clamp(x, static_cast<double>(kLogStdMin), static_cast<double>(kLogStdMax));
}

bool ClampInactive(double x) {
  return x >= static_cast<double>(kLogStdMin) && x <= static_cast<double>(kLogStdMax);
}

// Index helpers for the documented layouts.
struct Index {
  int64_t H, A;
  size_t mu(int64_t b, int64_t h, int64_t j) const { return static_cast<size_t>((b * H + h) * 2 * A + j); }
  size_t log_std(int64_t b, int64_t h, int64_t j) const { return mu(b, h, j) + static_cast<size_t>(A); }
  size_t act(int64_t b, int64_t h, int64_t j) const { return static_cast<size_t>((b * H + h) * A + j); }
  size_t head(int64_t b, int64_t h) const { return static_cast<size_t>(b * H + h); }
};

}  // namespace

void SquashedGaussianForward(const SquashedGaussianShape& shape, std::span<const double> mlp_out,
                             std::span<const double> eps, std::span<double> u,
                             std::span<double> a, std::span<double> log_pi) {
  PBAC_CHECK(mlp_out.size() == static_cast<size_t>(shape.out_size()) &&
                 eps.size() == static_cast<size_t>(shape.action_size()) &&
                 u.size() == eps.size() && a.size() == eps.size() &&
                 log_pi.size() == static_cast<size_t>(shape.log_pi_size()),
             "ref::SquashedGaussianForward: sizes");
  const Index ix{shape.heads, shape.action_dim};
  const double half_log_2pi = 0.5 * std::log(2.0 * std::numbers::pi);
  for (int64_t b = 0; b < shape.batch; ++b) {
    for (int64_t h = 0; h < shape.heads; ++h) {
      double lp = 0.0;
      for (int64_t j = 0; j < shape.action_dim; ++j) {
        const double mu = mlp_out[ix.mu(b, h, j)];
        const double ls = ClampedLogStd(mlp_out[ix.log_std(b, h, j)]);
        const double sigma = std::exp(ls);
        const double e = eps[ix.act(b, h, j)];
        const double uu = mu + sigma * e;
        u[ix.act(b, h, j)] = uu;
        a[ix.act(b, h, j)] = std::tanh(uu);
        // log N(u; μ, σ) = −½((u − μ)/σ)² − log σ − ½ log 2π, with (u − μ)/σ = ε.
        lp += -0.5 * e * e - ls - half_log_2pi -
              2.0 * (std::numbers::ln2 - uu - Softplus(-2.0 * uu));
      }
      log_pi[ix.head(b, h)] = lp;
    }
  }
}

void SquashedGaussianBackward(const SquashedGaussianShape& shape, std::span<const double> mlp_out,
                              std::span<const double> eps, std::span<const double> u,
                              std::span<const double> d_a, std::span<const double> d_log_pi,
                              std::span<double> d_mlp_out) {
  PBAC_CHECK(mlp_out.size() == static_cast<size_t>(shape.out_size()) &&
                 eps.size() == static_cast<size_t>(shape.action_size()) &&
                 u.size() == eps.size() && (d_a.empty() || d_a.size() == eps.size()) &&
                 (d_log_pi.empty() || d_log_pi.size() == static_cast<size_t>(shape.log_pi_size())) &&
                 d_mlp_out.size() == mlp_out.size(),
             "ref::SquashedGaussianBackward: sizes");
  const Index ix{shape.heads, shape.action_dim};
  for (int64_t b = 0; b < shape.batch; ++b) {
    for (int64_t h = 0; h < shape.heads; ++h) {
      const double g_pi = d_log_pi.empty() ? 0.0 : d_log_pi[ix.head(b, h)];
      for (int64_t j = 0; j < shape.action_dim; ++j) {
        const double raw = mlp_out[ix.log_std(b, h, j)];
        const double sigma = std::exp(ClampedLogStd(raw));
        const double e = eps[ix.act(b, h, j)];
        const double t = std::tanh(u[ix.act(b, h, j)]);
        const double g_a = d_a.empty() ? 0.0 : d_a[ix.act(b, h, j)];
        // ∂a/∂μ = 1 − t², ∂a/∂log σ = (1 − t²) σ ε; ∂log π/∂μ = 2t, ∂log π/∂log σ = −1 + 2tσε.
        d_mlp_out[ix.mu(b, h, j)] = g_a * (1.0 - t * t) + g_pi * 2.0 * t;
        d_mlp_out[ix.log_std(b, h, j)] =
            ClampInactive(raw) ? g_a * (1.0 - t * t) * sigma * e + g_pi * (-1.0 + 2.0 * t * sigma * e)
                               : 0.0;
      }
    }
  }
}

void SquashedGaussianMeanAction(const SquashedGaussianShape& shape,
                                std::span<const double> mlp_out, std::span<double> a) {
  PBAC_CHECK(a.size() == static_cast<size_t>(shape.action_size()), "ref: a size");
  const Index ix{shape.heads, shape.action_dim};
  for (int64_t b = 0; b < shape.batch; ++b)
    for (int64_t h = 0; h < shape.heads; ++h)
      for (int64_t j = 0; j < shape.action_dim; ++j) a[ix.act(b, h, j)] = std::tanh(mlp_out[ix.mu(b, h, j)]);
}

void SquashedGaussianHeadMeanAction(const SquashedGaussianShape& shape,
                                    std::span<const double> mlp_out, std::span<double> a) {
  PBAC_CHECK(a.size() == static_cast<size_t>(shape.batch * shape.action_dim), "ref: a size");
  const Index ix{shape.heads, shape.action_dim};
  for (int64_t b = 0; b < shape.batch; ++b) {
    for (int64_t j = 0; j < shape.action_dim; ++j) {
      double sum = 0.0;
      for (int64_t h = 0; h < shape.heads; ++h) sum += std::tanh(mlp_out[ix.mu(b, h, j)]);
      a[static_cast<size_t>(b * shape.action_dim + j)] = sum / static_cast<double>(shape.heads);
    }
  }
}

AlphaLossResult AlphaLoss(double log_alpha, std::span<const double> log_pi,
                          double target_entropy) {
  PBAC_CHECK(!log_pi.empty(), "ref::AlphaLoss: empty");
  double total = 0.0;
  for (double lp : log_pi) total += std::exp(log_alpha) * (lp + target_entropy);
  AlphaLossResult r;
  r.loss = -total / static_cast<double>(log_pi.size());
  r.d_log_alpha = r.loss;  // d/d log α of −mean[exp(log α)(·)] is the loss itself
  return r;
}

}  // namespace pbac::kernels::ref
