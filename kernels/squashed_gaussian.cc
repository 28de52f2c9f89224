#include "kernels/squashed_gaussian.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "core/error.h"

namespace pbac::kernels {
namespace {

// Rows per ParallelFor chunk. Elementwise work, so the value affects speed only.
constexpr int64_t kRowChunk = 16;

// −½ log 2π − 2 log 2: the per-dimension constant of log π.
constexpr double kLogPiConstant = -0.5 * 1.8378770664093454835606594728112 -
                                  2.0 * std::numbers::ln2;

inline float ClampLogStd(float x) { return std::min(std::max(x, kLogStdMin), kLogStdMax); }

void CheckShape(const SquashedGaussianShape& s, std::span<const float> mlp_out,
                std::span<const float> eps) {
  PBAC_CHECK(s.batch >= 0 && s.heads >= 1 && s.action_dim >= 1,
             "squashed Gaussian: shape B={} H={} A={}", s.batch, s.heads, s.action_dim);
  PBAC_CHECK(mlp_out.size() == static_cast<size_t>(s.out_size()),
             "squashed Gaussian: mlp_out has {} values, expected {}", mlp_out.size(),
             s.out_size());
  PBAC_CHECK(eps.size() == static_cast<size_t>(s.action_size()),
             "squashed Gaussian: eps has {} values, expected {}", eps.size(), s.action_size());
}

void CheckSize(std::span<const float> x, int64_t expected, bool optional, const char* name) {
  PBAC_CHECK((optional && x.empty()) || x.size() == static_cast<size_t>(expected),
             "squashed Gaussian: {} has {} values, expected {}", name, x.size(), expected);
}

struct ForwardArgs {
  SquashedGaussianShape shape;
  const float* mlp_out;
  const float* eps;
  float* u;  // may be null
  float* a;
  float* log_pi;
};

void ForwardRows(const ForwardArgs& p, int64_t row_begin, int64_t row_end) {
  const int64_t H = p.shape.heads;
  const int64_t A = p.shape.action_dim;
  const double constant = kLogPiConstant * static_cast<double>(A);
  for (int64_t b = row_begin; b < row_end; ++b) {
    for (int64_t h = 0; h < H; ++h) {
      const float* mu = p.mlp_out + (b * H + h) * 2 * A;
      const float* log_std = mu + A;
      const int64_t base = (b * H + h) * A;
      const float* eps = p.eps + base;
      float* a = p.a + base;
      double sum = constant;
      for (int64_t j = 0; j < A; ++j) {
        const float ls = ClampLogStd(log_std[j]);
        const float sigma = std::exp(ls);
        const float e = eps[j];
        const float u = mu[j] + sigma * e;
        // tanh and log(1 − tanh²) from one exponential, in double: 1 − e^{−2|u|} has no
        // harmful cancellation at double precision for the float result.
        const double abs_u = std::fabs(static_cast<double>(u));
        const double e2 = std::exp(-2.0 * abs_u);  // e^{−2|u|}, in (0, 1]
        const double one_plus = 1.0 + e2;
        const double inv_one_plus = 1.0 / one_plus;
        a[j] = static_cast<float>(std::copysign((1.0 - e2) * inv_one_plus, static_cast<double>(u)));
        if (p.u != nullptr) p.u[base + j] = u;
        const double ed = static_cast<double>(e);
        // log(1 + e^{−2|u|}) by the float log of the rounded argument plus the first-order
        // correction for that rounding: ~3e-8 absolute, about half the double log's cost.
        const float one_plus_f = static_cast<float>(one_plus);
        const double log_one_plus = static_cast<double>(std::log(one_plus_f)) +
                                    (one_plus - static_cast<double>(one_plus_f)) * inv_one_plus;
        sum += -0.5 * ed * ed - static_cast<double>(ls) + 2.0 * abs_u + 2.0 * log_one_plus;
      }
      p.log_pi[b * H + h] = static_cast<float>(sum);
    }
  }
}

struct BackwardArgs {
  SquashedGaussianShape shape;
  const float* mlp_out;
  const float* eps;
  const float* u;
  const float* d_a;       // may be null
  const float* d_log_pi;  // may be null
  float* d_out;
};

void BackwardRows(const BackwardArgs& p, int64_t row_begin, int64_t row_end) {
  const int64_t H = p.shape.heads;
  const int64_t A = p.shape.action_dim;
  for (int64_t b = row_begin; b < row_end; ++b) {
    for (int64_t h = 0; h < H; ++h) {
      const float* log_std = p.mlp_out + (b * H + h) * 2 * A + A;
      float* d_mu = p.d_out + (b * H + h) * 2 * A;
      float* d_log_std = d_mu + A;
      const int64_t base = (b * H + h) * A;
      const float g_pi = p.d_log_pi != nullptr ? p.d_log_pi[b * H + h] : 0.0f;
      for (int64_t j = 0; j < A; ++j) {
        const float raw = log_std[j];
        const bool inside = raw >= kLogStdMin && raw <= kLogStdMax;
        const float sigma_eps = std::exp(ClampLogStd(raw)) * p.eps[base + j];
        const float u = p.u[base + j];
        const float e = std::exp(-2.0f * std::fabs(u));  // e^{−2|u|}
        const float one_plus = 1.0f + e;
        const float a = std::copysign((1.0f - e) / one_plus, u);
        const float one_minus_a2 = 4.0f * e / (one_plus * one_plus);  // 1 − tanh² u
        const float g_a = p.d_a != nullptr ? p.d_a[base + j] : 0.0f;
        const float g_u = g_a * one_minus_a2;
        d_mu[j] = g_u + 2.0f * g_pi * a;
        d_log_std[j] = inside ? g_u * sigma_eps + g_pi * (2.0f * a * sigma_eps - 1.0f) : 0.0f;
      }
    }
  }
}

ForwardArgs MakeForward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                        std::span<const float> eps, std::span<float> u, std::span<float> a,
                        std::span<float> log_pi) {
  CheckShape(shape, mlp_out, eps);
  CheckSize(u, shape.action_size(), /*optional=*/true, "u");
  CheckSize(a, shape.action_size(), false, "a");
  CheckSize(log_pi, shape.log_pi_size(), false, "log_pi");
  return {shape, mlp_out.data(), eps.data(), u.empty() ? nullptr : u.data(), a.data(),
          log_pi.data()};
}

BackwardArgs MakeBackward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                          std::span<const float> eps, std::span<const float> u,
                          std::span<const float> d_a, std::span<const float> d_log_pi,
                          std::span<float> d_mlp_out) {
  CheckShape(shape, mlp_out, eps);
  CheckSize(u, shape.action_size(), false, "u");
  CheckSize(d_a, shape.action_size(), true, "d_a");
  CheckSize(d_log_pi, shape.log_pi_size(), true, "d_log_pi");
  CheckSize(d_mlp_out, shape.out_size(), false, "d_mlp_out");
  return {shape,
          mlp_out.data(),
          eps.data(),
          u.data(),
          d_a.empty() ? nullptr : d_a.data(),
          d_log_pi.empty() ? nullptr : d_log_pi.data(),
          d_mlp_out.data()};
}

// Rows [row_begin, row_end) of the coordinate-addressed normals (see FillStandardNormal).
void FillNormalRows(const core::StreamKey& key, uint64_t draw_index, int64_t row_begin,
                    int64_t row_end, int64_t cols, float* out) {
  for (int64_t r = row_begin; r < row_end; ++r) {
    float* row = out + r * cols;
    for (int64_t c = 0; c < cols; c += 4) {
      const std::array<uint64_t, 4> w = core::RandomBlock(
          key, {draw_index, static_cast<uint64_t>(r), static_cast<uint64_t>(c / 4), 0});
      double z[4];
      for (int pair = 0; pair < 2; ++pair) {
        const double u1 = static_cast<double>((w[2 * pair] >> 11) + 1) * 0x1.0p-53;  // (0, 1]
        const double u2 = core::BitsToUnitDouble(w[2 * pair + 1]);
        const double radius = std::sqrt(-2.0 * std::log(u1));
        const double angle = 2.0 * std::numbers::pi * u2;
        z[2 * pair] = radius * std::cos(angle);
        z[2 * pair + 1] = radius * std::sin(angle);
      }
      const int64_t n = std::min<int64_t>(4, cols - c);
      for (int64_t i = 0; i < n; ++i) row[c + i] = static_cast<float>(z[i]);
    }
  }
}

}  // namespace

void SquashedGaussianForward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                             std::span<const float> eps, std::span<float> u, std::span<float> a,
                             std::span<float> log_pi) {
  const ForwardArgs p = MakeForward(shape, mlp_out, eps, u, a, log_pi);
  ForwardRows(p, 0, shape.batch);
}

void SquashedGaussianForward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                             std::span<const float> eps, std::span<float> u, std::span<float> a,
                             std::span<float> log_pi, core::ThreadPool& pool) {
  const ForwardArgs p = MakeForward(shape, mlp_out, eps, u, a, log_pi);
  pool.ParallelFor(shape.batch, kRowChunk,
                   [&](int64_t begin, int64_t end) { ForwardRows(p, begin, end); });
}

void SquashedGaussianBackward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                              std::span<const float> eps, std::span<const float> u,
                              std::span<const float> d_a, std::span<const float> d_log_pi,
                              std::span<float> d_mlp_out) {
  const BackwardArgs p = MakeBackward(shape, mlp_out, eps, u, d_a, d_log_pi, d_mlp_out);
  BackwardRows(p, 0, shape.batch);
}

void SquashedGaussianBackward(const SquashedGaussianShape& shape, std::span<const float> mlp_out,
                              std::span<const float> eps, std::span<const float> u,
                              std::span<const float> d_a, std::span<const float> d_log_pi,
                              std::span<float> d_mlp_out, core::ThreadPool& pool) {
  const BackwardArgs p = MakeBackward(shape, mlp_out, eps, u, d_a, d_log_pi, d_mlp_out);
  pool.ParallelFor(shape.batch, kRowChunk,
                   [&](int64_t begin, int64_t end) { BackwardRows(p, begin, end); });
}

void SquashedGaussianMeanAction(const SquashedGaussianShape& shape,
                                std::span<const float> mlp_out, std::span<float> a) {
  CheckShape(shape, mlp_out, a);  // a has the size of eps
  const int64_t A = shape.action_dim;
  const int64_t rows = shape.batch * shape.heads;  // (b, h) pairs, in memory order
  for (int64_t r = 0; r < rows; ++r) {
    const float* mu = mlp_out.data() + r * 2 * A;
    float* out = a.data() + r * A;
    for (int64_t j = 0; j < A; ++j) out[j] = std::tanh(mu[j]);
  }
}

void SquashedGaussianHeadMeanAction(const SquashedGaussianShape& shape,
                                    std::span<const float> mlp_out, std::span<float> a) {
  PBAC_CHECK(shape.batch >= 0 && shape.heads >= 1 && shape.action_dim >= 1,
             "squashed Gaussian: shape B={} H={} A={}", shape.batch, shape.heads,
             shape.action_dim);
  CheckSize(mlp_out, shape.out_size(), false, "mlp_out");
  CheckSize(a, shape.batch * shape.action_dim, false, "a");
  const int64_t H = shape.heads;
  const int64_t A = shape.action_dim;
  const double inv_h = 1.0 / static_cast<double>(H);
  for (int64_t b = 0; b < shape.batch; ++b) {
    float* out = a.data() + b * A;
    for (int64_t j = 0; j < A; ++j) {
      double sum = 0.0;
      for (int64_t h = 0; h < H; ++h) {
        sum += static_cast<double>(std::tanh(mlp_out[static_cast<size_t>((b * H + h) * 2 * A + j)]));
      }
      out[j] = static_cast<float>(sum * inv_h);
    }
  }
}

void FillStandardNormal(core::RngStream& rng, std::span<float> out) {
  for (float& x : out) x = static_cast<float>(rng.Normal());
}

void FillStandardNormal(const core::StreamKey& key, uint64_t draw_index, int64_t rows,
                        int64_t cols, std::span<float> out, core::ThreadPool* pool) {
  PBAC_CHECK(rows >= 0 && cols >= 0 && out.size() == static_cast<size_t>(rows * cols),
             "FillStandardNormal: {} values for {}x{}", out.size(), rows, cols);
  if (pool != nullptr) {
    constexpr int64_t kValuesPerChunk = 4096;  // ~50 µs of Box-Muller per pool task
    const int64_t rows_per_chunk = std::max<int64_t>(1, kValuesPerChunk / std::max<int64_t>(1, cols));
    pool->ParallelFor(rows, rows_per_chunk, [&](int64_t begin, int64_t end) {
      FillNormalRows(key, draw_index, begin, end, cols, out.data());
    });
    return;
  }
  FillNormalRows(key, draw_index, 0, rows, cols, out.data());
}

AlphaLossResult AlphaLoss(double log_alpha, std::span<const float> log_pi, double target_entropy) {
  PBAC_CHECK(!log_pi.empty(), "AlphaLoss: no log-probabilities");
  double sum = 0.0;
  for (float lp : log_pi) sum += static_cast<double>(lp);
  const double mean = sum / static_cast<double>(log_pi.size());
  AlphaLossResult r;
  r.loss = -std::exp(log_alpha) * (mean + target_entropy);
  r.d_log_alpha = r.loss;
  return r;
}

}  // namespace pbac::kernels
