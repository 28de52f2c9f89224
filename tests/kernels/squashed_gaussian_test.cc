// kernels/squashed_gaussian.h: the §1.2a test vector, fast vs double reference, backward vs
// finite differences, the log σ clamp, eval actions, noise, the α loss (§2.5).
#include "kernels/squashed_gaussian.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ref/squashed_gaussian_ref.h"

namespace pbac::kernels {
namespace {

std::vector<double> ToDouble(const std::vector<float>& x) { return {x.begin(), x.end()}; }

bool SameBytes(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

struct Case {
  SquashedGaussianShape shape;
  std::vector<float> out, eps, d_a, d_log_pi;
};

// μ in [−2, 2], log σ in [−3, 1], ε ~ N(0, 1), gradients in [−1, 1].
Case RandomCase(int64_t B, int64_t H, int64_t A, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, static_cast<uint64_t>(B * 10000 + H * 100 + A));
  Case c;
  c.shape = {B, H, A};
  c.out.resize(static_cast<size_t>(c.shape.out_size()));
  for (int64_t r = 0; r < B * H; ++r) {
    for (int64_t j = 0; j < A; ++j) {
      c.out[static_cast<size_t>(r * 2 * A + j)] = static_cast<float>(rng.Uniform(-2.0, 2.0));
      c.out[static_cast<size_t>(r * 2 * A + A + j)] = static_cast<float>(rng.Uniform(-3.0, 1.0));
    }
  }
  c.eps.resize(static_cast<size_t>(c.shape.action_size()));
  FillStandardNormal(rng, c.eps);
  c.d_a.resize(c.eps.size());
  for (auto& g : c.d_a) g = static_cast<float>(rng.Uniform(-1.0, 1.0));
  c.d_log_pi.resize(static_cast<size_t>(c.shape.log_pi_size()));
  for (auto& g : c.d_log_pi) g = static_cast<float>(rng.Uniform(-1.0, 1.0));
  return c;
}

struct Forward {
  std::vector<float> u, a, log_pi;
};

Forward RunForward(const Case& c) {
  Forward f;
  f.u.resize(c.eps.size());
  f.a.resize(c.eps.size());
  f.log_pi.resize(c.d_log_pi.size());
  SquashedGaussianForward(c.shape, c.out, c.eps, f.u, f.a, f.log_pi);
  return f;
}

struct ForwardD {
  std::vector<double> u, a, log_pi;
};

ForwardD RunRefForward(const SquashedGaussianShape& s, const std::vector<double>& out,
                       const std::vector<double>& eps) {
  ForwardD f;
  f.u.resize(eps.size());
  f.a.resize(eps.size());
  f.log_pi.resize(static_cast<size_t>(s.log_pi_size()));
  ref::SquashedGaussianForward(s, out, eps, f.u, f.a, f.log_pi);
  return f;
}

// ---- the spec's test vector ---------------------------------------------------------------------

TEST(SquashedGaussian, SpecTestVector) {
  // μ = [0.1, −0.3], log σ = [−0.5, 0.2], u = [0.4, −1.0]; ε = (u − μ)/σ.
  const double mu[2] = {0.1, -0.3}, log_std[2] = {-0.5, 0.2}, u[2] = {0.4, -1.0};
  std::vector<double> eps_d(2);
  for (int j = 0; j < 2; ++j) eps_d[j] = (u[j] - mu[j]) / std::exp(log_std[j]);
  const SquashedGaussianShape shape{1, 1, 2};

  const ForwardD r = RunRefForward(shape, {mu[0], mu[1], log_std[0], log_std[1]}, eps_d);
  EXPECT_NEAR(r.u[0], 0.4, 1e-15);
  EXPECT_NEAR(r.u[1], -1.0, 1e-15);
  EXPECT_NEAR(r.a[0], 0.3799490, 1e-7);
  EXPECT_NEAR(r.a[1], -0.7615942, 1e-7);
  EXPECT_NEAR(r.log_pi[0], -0.8009595282, 1e-10);

  Case c;
  c.shape = shape;
  c.out = {0.1f, -0.3f, -0.5f, 0.2f};
  c.eps = {static_cast<float>(eps_d[0]), static_cast<float>(eps_d[1])};
  c.d_log_pi.resize(1);
  const Forward f = RunForward(c);
  EXPECT_NEAR(f.u[0], 0.4, 1e-7);
  EXPECT_NEAR(f.u[1], -1.0, 1e-7);
  EXPECT_NEAR(f.a[0], 0.3799490, 2e-7);
  EXPECT_NEAR(f.a[1], -0.7615942, 2e-7);
  EXPECT_NEAR(f.log_pi[0], -0.8009595282, 1e-6);
}

// ---- fast vs reference --------------------------------------------------------------------------

TEST(SquashedGaussian, FastMatchesReference) {
  for (int64_t A : {1, 3, 17}) {
    for (int64_t H : {1, 10}) {
      SCOPED_TRACE(testing::Message() << "A=" << A << " H=" << H);
      Case c = RandomCase(9, H, A, 1);
      // A few log σ outside the clamp range.
      c.out[static_cast<size_t>(A)] = -25.0f;
      c.out[c.out.size() - 1] = 7.0f;
      const Forward f = RunForward(c);
      const std::vector<double> out_d = ToDouble(c.out);
      const std::vector<double> eps_d = ToDouble(c.eps);
      const ForwardD r = RunRefForward(c.shape, out_d, eps_d);
      for (size_t i = 0; i < f.a.size(); ++i) {
        ASSERT_NEAR(f.u[i], r.u[i], 1e-6 * (1.0 + std::abs(r.u[i]))) << i;
        // The fused kernel rounds u to float (as torch does); a inherits that rounding.
        ASSERT_NEAR(f.a[i], r.a[i], 0x1.0p-22 * (1.0 + std::abs(r.u[i]))) << i;
      }
      for (size_t i = 0; i < f.log_pi.size(); ++i) {
        ASSERT_NEAR(f.log_pi[i], r.log_pi[i], 2e-6 * (1.0 + std::abs(r.log_pi[i]))) << i;
      }

      std::vector<float> d_out(c.out.size());
      SquashedGaussianBackward(c.shape, c.out, c.eps, f.u, c.d_a, c.d_log_pi, d_out);
      std::vector<double> d_out_ref(c.out.size());
      ref::SquashedGaussianBackward(c.shape, out_d, eps_d, r.u, ToDouble(c.d_a),
                                    ToDouble(c.d_log_pi), d_out_ref);
      for (size_t i = 0; i < d_out.size(); ++i) {
        ASSERT_NEAR(d_out[i], d_out_ref[i], 4e-6 * (1.0 + std::abs(d_out_ref[i]))) << i;
      }
      EXPECT_EQ(d_out[static_cast<size_t>(A)], 0.0f);  // clamped log σ
      EXPECT_EQ(d_out[d_out.size() - 1], 0.0f);

      // Either gradient input may be empty.
      std::vector<float> only_a(c.out.size()), only_pi(c.out.size());
      SquashedGaussianBackward(c.shape, c.out, c.eps, f.u, c.d_a, {}, only_a);
      SquashedGaussianBackward(c.shape, c.out, c.eps, f.u, {}, c.d_log_pi, only_pi);
      std::vector<double> only_a_ref(c.out.size()), only_pi_ref(c.out.size());
      ref::SquashedGaussianBackward(c.shape, out_d, eps_d, r.u, ToDouble(c.d_a), {}, only_a_ref);
      ref::SquashedGaussianBackward(c.shape, out_d, eps_d, r.u, {}, ToDouble(c.d_log_pi),
                                    only_pi_ref);
      for (size_t i = 0; i < d_out.size(); ++i) {
        ASSERT_NEAR(only_a[i], only_a_ref[i], 4e-6 * (1.0 + std::abs(only_a_ref[i]))) << i;
        ASSERT_NEAR(only_pi[i], only_pi_ref[i], 4e-6 * (1.0 + std::abs(only_pi_ref[i]))) << i;
      }

      // u is optional in the forward.
      std::vector<float> a2(f.a.size()), lp2(f.log_pi.size());
      SquashedGaussianForward(c.shape, c.out, c.eps, {}, a2, lp2);
      EXPECT_TRUE(SameBytes(a2, f.a));
      EXPECT_TRUE(SameBytes(lp2, f.log_pi));
    }
  }
}

TEST(SquashedGaussian, SaturatedActions) {
  // Large |u|: a → ±1 and 1 − a² must stay accurate (no cancellation).
  Case c;
  c.shape = {1, 1, 4};
  c.out = {6.0f, -9.0f, 12.0f, 0.0f, -2.0f, -2.0f, -2.0f, -2.0f};
  c.eps = {0.5f, -0.5f, 1.0f, 1e-4f};
  c.d_a = {1.0f, 1.0f, 1.0f, 1.0f};
  c.d_log_pi = {0.5f};
  const Forward f = RunForward(c);
  const std::vector<double> out_d = ToDouble(c.out), eps_d = ToDouble(c.eps);
  const ForwardD r = RunRefForward(c.shape, out_d, eps_d);
  EXPECT_NEAR(f.log_pi[0], r.log_pi[0], 1e-5 * std::abs(r.log_pi[0]));
  std::vector<float> d_out(8);
  SquashedGaussianBackward(c.shape, c.out, c.eps, f.u, c.d_a, c.d_log_pi, d_out);
  std::vector<double> d_ref(8);
  ref::SquashedGaussianBackward(c.shape, out_d, eps_d, r.u, ToDouble(c.d_a), ToDouble(c.d_log_pi),
                                d_ref);
  for (size_t i = 0; i < 8; ++i) EXPECT_NEAR(d_out[i], d_ref[i], 1e-6 * (1.0 + std::abs(d_ref[i]))) << i;
  // The action part of dμ for u ≈ 6.07: 1 − tanh² ≈ 2.2e-5, to float relative precision.
  std::vector<float> only_a(8);
  SquashedGaussianBackward(c.shape, c.out, c.eps, f.u, c.d_a, {}, only_a);
  const double t = std::tanh(static_cast<double>(f.u[0]));
  EXPECT_NEAR(only_a[0], 1.0 - t * t, 1e-6 * (1.0 - t * t));
}

// ---- backward vs finite differences (double reference) ------------------------------------------

TEST(SquashedGaussian, BackwardMatchesFiniteDifferences) {
  for (int64_t A : {1, 3}) {
    for (int64_t H : {1, 3}) {
      const Case c = RandomCase(2, H, A, 2);
      std::vector<double> out = ToDouble(c.out);
      const std::vector<double> eps = ToDouble(c.eps);
      const std::vector<double> w_a = ToDouble(c.d_a);
      const std::vector<double> w_pi = ToDouble(c.d_log_pi);
      // L = Σ w_a·a + Σ w_π·log π, ε held fixed.
      auto loss = [&](const std::vector<double>& o) {
        const ForwardD f = RunRefForward(c.shape, o, eps);
        double l = 0.0;
        for (size_t i = 0; i < f.a.size(); ++i) l += w_a[i] * f.a[i];
        for (size_t i = 0; i < f.log_pi.size(); ++i) l += w_pi[i] * f.log_pi[i];
        return l;
      };
      const ForwardD f = RunRefForward(c.shape, out, eps);
      std::vector<double> grad(out.size());
      ref::SquashedGaussianBackward(c.shape, out, eps, f.u, w_a, w_pi, grad);
      const double h = 1e-6;
      for (size_t i = 0; i < out.size(); ++i) {
        const double x = out[i];
        out[i] = x + h;
        const double plus = loss(out);
        out[i] = x - h;
        const double minus = loss(out);
        out[i] = x;
        EXPECT_NEAR(grad[i], (plus - minus) / (2.0 * h), 1e-8 * (1.0 + std::abs(grad[i])))
            << "A=" << A << " H=" << H << " i=" << i;
      }
    }
  }
}

TEST(SquashedGaussian, LogStdClamp) {
  // Head with log σ = −20 (below) and 5 (above): σ uses the clamped value, gradient is zero.
  Case c;
  c.shape = {1, 1, 2};
  c.out = {0.3f, -0.2f, -20.0f, 5.0f};
  c.eps = {0.7f, -1.1f};
  c.d_a = {0.4f, -0.8f};
  c.d_log_pi = {0.25f};
  const Forward f = RunForward(c);
  Case clamped = c;
  clamped.out = {0.3f, -0.2f, kLogStdMin, kLogStdMax};
  const Forward g = RunForward(clamped);
  EXPECT_TRUE(SameBytes(f.u, g.u));
  EXPECT_TRUE(SameBytes(f.a, g.a));
  EXPECT_TRUE(SameBytes(f.log_pi, g.log_pi));
  std::vector<float> d_out(4);
  SquashedGaussianBackward(c.shape, c.out, c.eps, f.u, c.d_a, c.d_log_pi, d_out);
  EXPECT_EQ(d_out[2], 0.0f);
  EXPECT_EQ(d_out[3], 0.0f);
  EXPECT_NE(d_out[0], 0.0f);
  EXPECT_NE(d_out[1], 0.0f);
  // At the bounds themselves the gradient passes (torch.clamp's convention).
  std::vector<float> d_bound(4);
  SquashedGaussianBackward(clamped.shape, clamped.out, clamped.eps, g.u, c.d_a, c.d_log_pi,
                           d_bound);
  EXPECT_NE(d_bound[2], 0.0f);
  EXPECT_NE(d_bound[3], 0.0f);
  EXPECT_EQ(d_bound[0], d_out[0]);
  // The reference agrees.
  std::vector<double> d_ref(4);
  const ForwardD r = RunRefForward(c.shape, ToDouble(c.out), ToDouble(c.eps));
  ref::SquashedGaussianBackward(c.shape, ToDouble(c.out), ToDouble(c.eps), r.u, ToDouble(c.d_a),
                                ToDouble(c.d_log_pi), d_ref);
  EXPECT_EQ(d_ref[2], 0.0);
  EXPECT_EQ(d_ref[3], 0.0);
}

// ---- eval actions -------------------------------------------------------------------------------

TEST(SquashedGaussian, EvalActions) {
  for (int64_t A : {1, 3, 17}) {
    for (int64_t H : {1, 10}) {
      const Case c = RandomCase(5, H, A, 3);
      std::vector<float> a(static_cast<size_t>(c.shape.action_size()));
      SquashedGaussianMeanAction(c.shape, c.out, a);
      std::vector<double> a_ref(a.size());
      ref::SquashedGaussianMeanAction(c.shape, ToDouble(c.out), a_ref);
      for (size_t i = 0; i < a.size(); ++i) ASSERT_NEAR(a[i], a_ref[i], 2e-7) << i;
      std::vector<float> mean(static_cast<size_t>(5 * A));
      SquashedGaussianHeadMeanAction(c.shape, c.out, mean);
      std::vector<double> mean_ref(mean.size());
      ref::SquashedGaussianHeadMeanAction(c.shape, ToDouble(c.out), mean_ref);
      for (size_t i = 0; i < mean.size(); ++i) ASSERT_NEAR(mean[i], mean_ref[i], 2e-7) << i;
      // The head mean is the mean of the per-head actions.
      for (int64_t b = 0; b < 5; ++b) {
        for (int64_t j = 0; j < A; ++j) {
          double s = 0.0;
          for (int64_t h = 0; h < H; ++h) s += a[static_cast<size_t>((b * H + h) * A + j)];
          EXPECT_NEAR(mean[static_cast<size_t>(b * A + j)], s / static_cast<double>(H), 1e-7);
        }
      }
      if (H == 1) {
        EXPECT_TRUE(SameBytes(a, mean));
      }
    }
  }
}

// ---- threads ------------------------------------------------------------------------------------

TEST(SquashedGaussian, ByteIdenticalForAnyThreadCount) {
  const Case c = RandomCase(100, 10, 6, 4);
  const Forward f = RunForward(c);
  std::vector<float> d0(c.out.size());
  SquashedGaussianBackward(c.shape, c.out, c.eps, f.u, c.d_a, c.d_log_pi, d0);
  for (int threads : {1, 2, 4}) {
    core::ThreadPool pool(threads);
    Forward g;
    g.u.resize(f.u.size());
    g.a.resize(f.a.size());
    g.log_pi.resize(f.log_pi.size());
    SquashedGaussianForward(c.shape, c.out, c.eps, g.u, g.a, g.log_pi, pool);
    EXPECT_TRUE(SameBytes(g.u, f.u));
    EXPECT_TRUE(SameBytes(g.a, f.a));
    EXPECT_TRUE(SameBytes(g.log_pi, f.log_pi));
    std::vector<float> d(c.out.size());
    SquashedGaussianBackward(c.shape, c.out, c.eps, g.u, c.d_a, c.d_log_pi, d, pool);
    EXPECT_TRUE(SameBytes(d, d0));
  }
}

TEST(SquashedGaussian, RejectsBadShapes) {
  const Case c = RandomCase(3, 2, 2, 5);
  std::vector<float> a(12), lp(5);  // log_pi should have 6
  EXPECT_THROW(SquashedGaussianForward(c.shape, c.out, c.eps, {}, a, lp), core::Error);
}

// ---- noise --------------------------------------------------------------------------------------

TEST(StandardNormal, SequentialMatchesStream) {
  core::RngStream a(5, core::StreamPurpose::kPolicyNoise, 0);
  core::RngStream b = a;
  std::vector<float> x(101);
  FillStandardNormal(a, x);
  for (float v : x) EXPECT_EQ(v, static_cast<float>(b.Normal()));
}

TEST(StandardNormal, KeyedIsAddressedAndStandard) {
  const core::StreamKey key{9, core::StreamPurpose::kPolicyNoise, 2};
  const int64_t rows = 500, cols = 203;
  std::vector<float> x(static_cast<size_t>(rows * cols));
  FillStandardNormal(key, 7, rows, cols, x);
  std::vector<float> again(x.size());
  FillStandardNormal(key, 7, rows, cols, again);
  EXPECT_TRUE(SameBytes(x, again));
  // A sub-block (fewer rows, fewer columns) has the same values.
  std::vector<float> small(3 * 5);
  FillStandardNormal(key, 7, 3, 5, small);
  for (int64_t r = 0; r < 3; ++r)
    for (int64_t c = 0; c < 5; ++c)
      EXPECT_EQ(small[static_cast<size_t>(r * 5 + c)], x[static_cast<size_t>(r * cols + c)]);
  // Another draw index gives other numbers.
  std::vector<float> other(x.size());
  FillStandardNormal(key, 8, rows, cols, other);
  int64_t same = 0;
  for (size_t i = 0; i < x.size(); ++i) same += x[i] == other[i];
  EXPECT_LT(same, 10);
  // Moments within 5 standard errors: mean (se 1/√n), variance (se √(2/n)), 4th moment 3.
  double s1 = 0.0, s2 = 0.0, s4 = 0.0;
  for (float v : x) {
    const double d = v;
    s1 += d;
    s2 += d * d;
    s4 += d * d * d * d;
  }
  const double n = static_cast<double>(x.size());
  EXPECT_NEAR(s1 / n, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(s2 / n, 1.0, 5.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(s4 / n, 3.0, 5.0 * std::sqrt(96.0 / n));
}

// ---- α loss -------------------------------------------------------------------------------------

TEST(AlphaLoss, SpecTestVector) {
  const AlphaLossResult r = AlphaLoss(std::log(0.5), std::vector<float>{-1.0f, 0.5f}, -2.0);
  EXPECT_NEAR(r.loss, 1.125, 1e-15);
  EXPECT_NEAR(r.d_log_alpha, 1.125, 1e-15);
  const AlphaLossResult q = ref::AlphaLoss(std::log(0.5), std::vector<double>{-1.0, 0.5}, -2.0);
  EXPECT_NEAR(q.loss, 1.125, 1e-15);
  EXPECT_NEAR(q.d_log_alpha, 1.125, 1e-15);
}

TEST(AlphaLoss, GradientMatchesFiniteDifference) {
  core::RngStream rng(3, core::StreamPurpose::kTest, 0);
  std::vector<float> lp(1000);
  for (auto& x : lp) x = static_cast<float>(rng.Uniform(-5.0, 3.0));
  const std::vector<double> lp_d = ToDouble(lp);
  const double log_alpha = -0.7, h = 1e-6;
  const AlphaLossResult r = AlphaLoss(log_alpha, lp, -6.0);
  const AlphaLossResult q = ref::AlphaLoss(log_alpha, lp_d, -6.0);
  EXPECT_NEAR(r.loss, q.loss, 1e-12 * std::abs(q.loss));
  const double fd =
      (ref::AlphaLoss(log_alpha + h, lp_d, -6.0).loss - ref::AlphaLoss(log_alpha - h, lp_d, -6.0).loss) /
      (2.0 * h);
  EXPECT_NEAR(r.d_log_alpha, fd, 1e-8);
}

}  // namespace
}  // namespace pbac::kernels
