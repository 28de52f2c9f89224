// kernels/pbac_loss.h: the §2.3 test vector, fast vs reference, finite differences, the ablation
// switches (kl_term, var_offset), drawn masks and determinism across thread counts.
#include "kernels/pbac_loss.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ref/pbac_loss_ref.h"

namespace pbac::kernels {
namespace {

using core::MatrixView;

struct Problem {
  int64_t K = 0;
  int64_t B = 0;
  std::vector<float> q, y;
  std::vector<uint8_t> mask;

  MatrixView<const float> qv() const { return {q.data(), K, B}; }
  MatrixView<const float> yv() const { return {y.data(), K, B}; }
  MatrixView<const uint8_t> mv() const { return {mask.data(), K, B}; }
  std::vector<double> qd() const { return {q.begin(), q.end()}; }
  std::vector<double> yd() const { return {y.begin(), y.end()}; }
};

Problem RandomProblem(int64_t K, int64_t B, uint64_t seed, double keep = 0.9) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, static_cast<uint64_t>(K * 10000 + B));
  Problem p;
  p.K = K;
  p.B = B;
  const size_t n = static_cast<size_t>(K * B);
  p.q.resize(n);
  p.y.resize(n);
  p.mask.resize(n);
  for (size_t i = 0; i < n; ++i) {
    p.q[i] = static_cast<float>(rng.Uniform(-3.0, 3.0));
    p.y[i] = static_cast<float>(p.q[i] + rng.Normal() * 0.5);
    p.mask[i] = rng.Bernoulli(keep) ? 1 : 0;
  }
  return p;
}

// The spec's test vector: K = 3, B = 2.
Problem SpecProblem() {
  Problem p;
  p.K = 3;
  p.B = 2;
  p.q = {1.0f, 2.0f, 1.5f, 1.0f, 0.5f, 3.0f};
  p.y = {1.2f, 2.5f, 1.4f, 1.5f, 0.9f, 2.0f};
  p.mask = {1, 1, 1, 0, 0, 1};
  return p;
}

bool SameBytes(const PbacLossTerms& a, const PbacLossTerms& b) {
  return std::memcmp(&a.loss, &b.loss, sizeof(double)) == 0 &&
         std::memcmp(&a.emp, &b.emp, sizeof(double)) == 0 &&
         std::memcmp(&a.kl_term, &b.kl_term, sizeof(double)) == 0 &&
         std::memcmp(&a.var_offset, &b.var_offset, sizeof(double)) == 0 &&
         a.num_clamped == b.num_clamped;
}

bool SameBytes(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// ---- the spec's test vector ---------------------------------------------------------------------

TEST(PbacLoss, SpecTestVector) {
  const Problem p = SpecProblem();
  const std::vector<double> expected_dq = {-0.30588730, -0.27238810, -0.75688254,
                                           0.0,         0.0,         0.07711429};
  PbacLossConfig config;  // γ 0.99, σ0² 1, c 1e-6

  // Reference on exact (double) inputs.
  std::vector<double> dq_ref(6);
  const std::vector<double> qd = {1.0, 2.0, 1.5, 1.0, 0.5, 3.0};
  const std::vector<double> yd = {1.2, 2.5, 1.4, 1.5, 0.9, 2.0};
  const PbacLossTerms r = ref::PbacLoss(qd, yd, p.mask, 3, 2, config, dq_ref);
  EXPECT_NEAR(r.emp, 0.2166666667, 1e-9);
  EXPECT_NEAR(r.kl_term, 0.0178320675, 1e-9);
  EXPECT_NEAR(r.var_offset, -0.1510830813, 1e-9);
  EXPECT_NEAR(r.loss, 0.0834156529, 1e-9);
  EXPECT_EQ(r.num_clamped, 0);
  for (size_t i = 0; i < 6; ++i) EXPECT_NEAR(dq_ref[i], expected_dq[i], 1e-8) << i;

  // Fused kernel on the float inputs (y = 1.2, 1.4, 0.9 are not exact in float).
  std::vector<float> dq(6);
  const PbacLossTerms f = PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq.data(), 3, 2});
  EXPECT_NEAR(f.emp, 0.2166666667, 1e-7);
  EXPECT_NEAR(f.kl_term, 0.0178320675, 1e-7);
  EXPECT_NEAR(f.var_offset, -0.1510830813, 1e-7);
  EXPECT_NEAR(f.loss, 0.0834156529, 1e-7);
  for (size_t i = 0; i < 6; ++i) EXPECT_NEAR(dq[i], expected_dq[i], 1e-7) << i;
  // Masked-out entries get exactly zero gradient.
  EXPECT_EQ(dq[3], 0.0f);
  EXPECT_EQ(dq[4], 0.0f);
}

TEST(PbacLoss, SpecTestVectorAllOnesMask) {
  Problem p = SpecProblem();
  std::fill(p.mask.begin(), p.mask.end(), uint8_t{1});
  PbacLossConfig config;
  std::vector<double> dq_ref(6);
  const std::vector<double> qd = {1.0, 2.0, 1.5, 1.0, 0.5, 3.0};
  const std::vector<double> yd = {1.2, 2.5, 1.4, 1.5, 0.9, 2.0};
  const PbacLossTerms r = ref::PbacLoss(qd, yd, p.mask, 3, 2, config, dq_ref);
  EXPECT_NEAR(r.emp, 0.285, 1e-9);
  EXPECT_NEAR(r.kl_term, 0.5618513681, 1e-9);
  EXPECT_NEAR(r.var_offset, 0.6793535517, 1e-9);
  EXPECT_NEAR(r.loss, 1.5262049197, 1e-9);

  std::vector<float> dq(6);
  const PbacLossTerms f = PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq.data(), 3, 2});
  EXPECT_NEAR(f.emp, 0.285, 1e-7);
  EXPECT_NEAR(f.kl_term, 0.5618513681, 1e-7);
  EXPECT_NEAR(f.var_offset, 0.6793535517, 1e-7);
  EXPECT_NEAR(f.loss, 1.5262049197, 1e-7);
  for (size_t i = 0; i < 6; ++i) EXPECT_NEAR(dq[i], dq_ref[i], 1e-7) << i;
}

// ---- fused kernel vs reference -----------------------------------------------------------------

// The kernel's terms and dq (computed on float inputs) against the reference's on the same
// values in double.
void ExpectSameAsReference(const PbacLossTerms& f, const std::vector<float>& dq,
                           const PbacLossTerms& r, const std::vector<double>& dq_ref,
                           int64_t K, int64_t B) {
  auto near = [](double a, double b) { return std::abs(a - b) <= 1e-12 * (1.0 + std::abs(b)); };
  EXPECT_TRUE(near(f.emp, r.emp)) << f.emp << " vs " << r.emp;
  EXPECT_TRUE(near(f.kl_term, r.kl_term)) << f.kl_term << " vs " << r.kl_term;
  EXPECT_TRUE(near(f.var_offset, r.var_offset)) << f.var_offset << " vs " << r.var_offset;
  EXPECT_TRUE(near(f.loss, r.loss)) << f.loss << " vs " << r.loss;
  EXPECT_EQ(f.num_clamped, r.num_clamped);
  double scale = 0.0;
  for (double g : dq_ref) scale = std::max(scale, std::abs(g));
  int bad = 0;
  for (size_t i = 0; i < dq.size(); ++i) {
    // Both compute in double; the kernel rounds to float once.
    const double tol = 0x1.0p-23 * std::abs(dq_ref[i]) + 1e-12 * scale;
    if (std::abs(static_cast<double>(dq[i]) - dq_ref[i]) > tol && ++bad <= 5) {
      ADD_FAILURE() << "K=" << K << " B=" << B << " i=" << i << ": " << dq[i] << " vs "
                    << dq_ref[i];
    }
  }
  EXPECT_EQ(bad, 0);
}

void ExpectMatchesReference(const Problem& p, const PbacLossConfig& config) {
  const size_t n = p.q.size();
  std::vector<double> dq_ref(n);
  const PbacLossTerms r = ref::PbacLoss(p.qd(), p.yd(), p.mask, p.K, p.B, config, dq_ref);
  std::vector<float> dq(n);
  const PbacLossTerms f = PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq.data(), p.K, p.B});
  ExpectSameAsReference(f, dq, r, dq_ref, p.K, p.B);
}

TEST(PbacLoss, FastMatchesReference) {
  PbacLossConfig config;
  for (int64_t K : {2, 3, 10, 20}) {
    for (int64_t B : {1, 7, 256, 1000}) {
      SCOPED_TRACE(testing::Message() << "K=" << K << " B=" << B);
      ExpectMatchesReference(RandomProblem(K, B, 1), config);
    }
  }
  // Other constants, and a large batch (several tiles per chunk).
  config.gamma = 0.9;
  config.prior_variance = 2.5;
  config.variance_clamp = 1e-3;
  ExpectMatchesReference(RandomProblem(10, 5000, 2), config);
  ExpectMatchesReference(RandomProblem(1024, 9, 3), config);  // the largest K, narrowest tiles
}

TEST(PbacLoss, ClampedColumns) {
  // Column 0: all critics agree (v = 0); column 1: only one critic kept (v = q²/K); column 2:
  // all masked out; column 3: ordinary.
  Problem p = RandomProblem(4, 4, 4);
  for (int64_t k = 0; k < 4; ++k) {
    p.q[static_cast<size_t>(k * 4 + 0)] = 1.25f;
    p.mask[static_cast<size_t>(k * 4 + 0)] = 1;
    p.mask[static_cast<size_t>(k * 4 + 1)] = k == 2 ? 1 : 0;
    p.mask[static_cast<size_t>(k * 4 + 2)] = 0;
    p.mask[static_cast<size_t>(k * 4 + 3)] = 1;
  }
  PbacLossConfig config;
  std::vector<double> dq_ref(16);
  const PbacLossTerms r = ref::PbacLoss(p.qd(), p.yd(), p.mask, 4, 4, config, dq_ref);
  EXPECT_EQ(r.num_clamped, 2);  // columns 0 and 2
  ExpectMatchesReference(p, config);
  // Column 0's gradient is the two squared errors only: the variance term is clamped away.
  double ybar = 0.0;
  for (int64_t k = 0; k < 4; ++k) ybar += p.y[static_cast<size_t>(k * 4)] / 4.0;
  for (int64_t k = 0; k < 4; ++k) {
    const double q = 1.25;
    const double y = p.y[static_cast<size_t>(k * 4)];
    EXPECT_NEAR(dq_ref[static_cast<size_t>(k * 4)], 2.0 / 16.0 * (q - y) + 1.0 / 16.0 * (q - ybar),
                1e-15);
  }
}

// ---- gradient vs finite differences -------------------------------------------------------------

TEST(PbacLoss, GradientMatchesFiniteDifferences) {
  const Problem p = RandomProblem(4, 5, 5, 0.7);
  PbacLossConfig config;
  config.prior_variance = 0.7;
  const int64_t n = p.K * p.B;
  std::vector<double> q = p.qd();
  const std::vector<double> y = p.yd();
  std::vector<double> dq(static_cast<size_t>(n));
  ref::PbacLoss(q, y, p.mask, p.K, p.B, config, dq);
  std::vector<double> scratch(static_cast<size_t>(n));
  const double h = 1e-6;
  for (int64_t i = 0; i < n; ++i) {
    const double q0 = q[static_cast<size_t>(i)];
    q[static_cast<size_t>(i)] = q0 + h;
    const double plus = ref::PbacLoss(q, y, p.mask, p.K, p.B, config, scratch).loss;
    q[static_cast<size_t>(i)] = q0 - h;
    const double minus = ref::PbacLoss(q, y, p.mask, p.K, p.B, config, scratch).loss;
    q[static_cast<size_t>(i)] = q0;
    const double fd = (plus - minus) / (2.0 * h);
    EXPECT_NEAR(dq[static_cast<size_t>(i)], fd, 1e-8) << "i=" << i;
    if (p.mask[static_cast<size_t>(i)] == 0) {
      EXPECT_EQ(dq[static_cast<size_t>(i)], 0.0);
    }
  }
}

// ---- masks -------------------------------------------------------------------------------------

TEST(PbacLoss, AllZeroMaskGivesZeroGradient) {
  Problem p = RandomProblem(10, 256, 6);
  std::fill(p.mask.begin(), p.mask.end(), uint8_t{0});
  PbacLossConfig config;
  std::vector<float> dq(p.q.size(), 123.0f);
  const PbacLossTerms t = PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq.data(), p.K, p.B});
  for (float g : dq) ASSERT_EQ(g, 0.0f);
  // Only the clamped log-variance terms remain.
  const double log_c = std::log(config.variance_clamp);
  EXPECT_EQ(t.emp, 0.0);
  EXPECT_EQ(t.num_clamped, 256);
  EXPECT_NEAR(t.kl_term, -0.5 * log_c, 1e-12);
  EXPECT_NEAR(t.var_offset, -0.99 * 0.99 * log_c, 1e-12);
}

TEST(PbacLoss, NonBinaryMaskValuesCountAsOne) {
  Problem p = RandomProblem(3, 7, 7);
  PbacLossConfig config;
  std::vector<float> dq1(p.q.size()), dq2(p.q.size());
  const PbacLossTerms a = PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq1.data(), p.K, p.B});
  for (auto& m : p.mask) m = m != 0 ? 255 : 0;
  const PbacLossTerms b = PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq2.data(), p.K, p.B});
  EXPECT_TRUE(SameBytes(a, b));
  EXPECT_TRUE(SameBytes(dq1, dq2));
}

BootstrapMaskSource MaskSource(uint64_t update, uint64_t network = 0) {
  return {{77, core::StreamPurpose::kBootstrapMask, network}, update, 0.05};
}

std::vector<uint8_t> Draw(const BootstrapMaskSource& s, int64_t K, int64_t B) {
  std::vector<uint8_t> m(static_cast<size_t>(K * B));
  DrawBootstrapMask(s, {m.data(), K, B});
  return m;
}

TEST(PbacLossMask, FrequencyAndReference) {
  const int64_t K = 10, B = 10000;
  const std::vector<uint8_t> m = Draw(MaskSource(3), K, B);
  std::vector<uint8_t> r(m.size());
  ref::DrawBootstrapMask(MaskSource(3), K, B, r);
  EXPECT_EQ(m, r);
  int64_t zeros = 0;
  for (uint8_t x : m) {
    ASSERT_TRUE(x == 0 || x == 1);
    zeros += x == 0;
  }
  const double n = static_cast<double>(K * B);
  const double freq = static_cast<double>(zeros) / n;
  EXPECT_NEAR(freq, 0.05, 5.0 * std::sqrt(0.05 * 0.95 / n));  // 5 standard errors
  // Per critic too (each row is its own Bernoulli(0.95) sequence).
  for (int64_t k = 0; k < K; ++k) {
    int64_t row_zeros = 0;
    for (int64_t b = 0; b < B; ++b) row_zeros += m[static_cast<size_t>(k * B + b)] == 0;
    EXPECT_NEAR(static_cast<double>(row_zeros) / B, 0.05, 5.0 * std::sqrt(0.05 * 0.95 / B));
  }
  // Rate 0 keeps everything; rate 1 drops everything.
  BootstrapMaskSource all = MaskSource(3);
  all.rate = 0.0;
  for (uint8_t x : Draw(all, 3, 17)) EXPECT_EQ(x, 1);
  all.rate = 1.0;
  for (uint8_t x : Draw(all, 3, 17)) EXPECT_EQ(x, 0);
}

TEST(PbacLossMask, AddressedByUpdateCriticAndSample) {
  const std::vector<uint8_t> a = Draw(MaskSource(5), 10, 1000);
  EXPECT_EQ(a, Draw(MaskSource(5), 10, 1000));  // same key + update -> same mask
  auto differing = [](const std::vector<uint8_t>& x, const std::vector<uint8_t>& y) {
    int64_t d = 0;
    for (size_t i = 0; i < x.size(); ++i) d += x[i] != y[i];
    return d;
  };
  // Different update or network: independent masks differ in ~2·0.05·0.95 of the entries.
  EXPECT_GT(differing(a, Draw(MaskSource(6), 10, 1000)), 500);
  EXPECT_GT(differing(a, Draw(MaskSource(5, 1), 10, 1000)), 500);
  // A bit depends on (k, b) only, not on B: a narrower batch is a prefix of each row.
  const std::vector<uint8_t> narrow = Draw(MaskSource(5), 10, 7);
  for (int64_t k = 0; k < 10; ++k) {
    for (int64_t b = 0; b < 7; ++b) {
      EXPECT_EQ(narrow[static_cast<size_t>(k * 7 + b)], a[static_cast<size_t>(k * 1000 + b)]);
    }
  }
}

TEST(PbacLossMask, DrawnMaskLossEqualsExplicitMaskLoss) {
  const Problem p = RandomProblem(10, 1000, 8);
  PbacLossConfig config;
  const BootstrapMaskSource source = MaskSource(9);
  std::vector<float> dq(p.q.size());
  std::vector<uint8_t> mask_out(p.q.size(), 7);
  const PbacLossTerms drawn = PbacLossDrawnMask(p.qv(), p.yv(), source, config,
                                                {dq.data(), p.K, p.B}, {mask_out.data(), p.K, p.B});
  EXPECT_EQ(mask_out, Draw(source, p.K, p.B));
  std::vector<float> dq_explicit(p.q.size());
  const PbacLossTerms expl = PbacLoss(p.qv(), p.yv(), {mask_out.data(), p.K, p.B}, config,
                                      {dq_explicit.data(), p.K, p.B});
  EXPECT_TRUE(SameBytes(drawn, expl));
  EXPECT_TRUE(SameBytes(dq, dq_explicit));
  // Without mask_out: the same numbers.
  std::vector<float> dq_no_out(p.q.size());
  const PbacLossTerms no_out =
      PbacLossDrawnMask(p.qv(), p.yv(), source, config, {dq_no_out.data(), p.K, p.B}, {});
  EXPECT_TRUE(SameBytes(drawn, no_out));
  EXPECT_TRUE(SameBytes(dq, dq_no_out));
}

TEST(PbacLossDeterminism, ByteIdenticalForAnyThreadCount) {
  PbacLossConfig config;
  for (int64_t B : {1000, 5000}) {
    const Problem p = RandomProblem(10, B, 10);
    const BootstrapMaskSource source = MaskSource(11);
    std::vector<float> dq0(p.q.size());
    std::vector<uint8_t> m0(p.q.size());
    const PbacLossTerms t0 = PbacLossDrawnMask(p.qv(), p.yv(), source, config,
                                               {dq0.data(), p.K, B}, {m0.data(), p.K, B});
    std::vector<float> dqe0(p.q.size());
    const PbacLossTerms e0 = PbacLoss(p.qv(), p.yv(), p.mv(), config, {dqe0.data(), p.K, B});
    for (int threads : {1, 2, 4}) {
      SCOPED_TRACE(testing::Message() << "B=" << B << " threads=" << threads);
      core::ThreadPool pool(threads);
      std::vector<float> dq(p.q.size());
      std::vector<uint8_t> m(p.q.size());
      const PbacLossTerms t = PbacLossDrawnMask(p.qv(), p.yv(), source, config,
                                                {dq.data(), p.K, B}, {m.data(), p.K, B}, pool);
      EXPECT_TRUE(SameBytes(t, t0));
      EXPECT_TRUE(SameBytes(dq, dq0));
      EXPECT_EQ(m, m0);
      std::vector<float> dqe(p.q.size());
      const PbacLossTerms e =
          PbacLoss(p.qv(), p.yv(), p.mv(), config, {dqe.data(), p.K, B}, pool);
      EXPECT_TRUE(SameBytes(e, e0));
      EXPECT_TRUE(SameBytes(dqe, dqe0));
    }
  }
}

// ---- ablation switches: PbacLossConfig::kl_term and ::var_offset ------------------------------

struct Switches {
  bool kl_term;
  bool var_offset;
};
constexpr Switches kEverySwitch[] = {{true, true}, {false, true}, {true, false}, {false, false}};

PbacLossConfig WithSwitches(PbacLossConfig config, Switches s) {
  config.kl_term = s.kl_term;
  config.var_offset = s.var_offset;
  return config;
}

std::string Name(Switches s) {
  return std::string("kl_term=") + (s.kl_term ? "on" : "off") +
         " var_offset=" + (s.var_offset ? "on" : "off");
}

// The kernel's drawn mask as it reports it, after checking it against the reference's draw.
std::vector<uint8_t> DrawnMaskOf(const Problem& p, const BootstrapMaskSource& source,
                                 const PbacLossConfig& config) {
  std::vector<float> dq(p.q.size());
  std::vector<uint8_t> mask(p.q.size());
  PbacLossDrawnMask(p.qv(), p.yv(), source, config, {dq.data(), p.K, p.B},
                    {mask.data(), p.K, p.B});
  std::vector<uint8_t> expected(p.q.size());
  ref::DrawBootstrapMask(source, p.K, p.B, expected);
  EXPECT_EQ(mask, expected);
  return mask;
}

TEST(PbacLossSwitches, FastMatchesReferenceForEverySwitch) {
  PbacLossConfig base;
  base.gamma = 0.9;
  base.prior_variance = 0.7;
  // Column 0: all critics equal (v = 0, clamped); column 1: every critic masked out.
  Problem clamped = RandomProblem(4, 9, 13);
  for (int64_t k = 0; k < 4; ++k) {
    clamped.q[static_cast<size_t>(k * 9)] = -0.75f;
    clamped.mask[static_cast<size_t>(k * 9)] = 1;
    clamped.mask[static_cast<size_t>(k * 9 + 1)] = 0;
  }
  for (const Switches s : kEverySwitch) {
    SCOPED_TRACE(Name(s));
    const PbacLossConfig config = WithSwitches(base, s);
    // Explicit masks.
    ExpectMatchesReference(RandomProblem(3, 7, 21, 0.7), config);
    ExpectMatchesReference(RandomProblem(10, 1000, 22), config);
    ExpectMatchesReference(clamped, config);
    // Drawn masks (several chunks and tiles, a pool of 2), against the reference on the mask the
    // kernel drew, and byte-identical to the explicit-mask kernel on that mask.
    for (const int64_t B : {int64_t{7}, int64_t{5000}}) {
      const Problem p = RandomProblem(5, B, 23);
      BootstrapMaskSource source = MaskSource(14);
      source.rate = 0.3;
      core::ThreadPool pool(2);
      std::vector<float> dq(p.q.size());
      std::vector<uint8_t> mask(p.q.size());
      const PbacLossTerms f = PbacLossDrawnMask(p.qv(), p.yv(), source, config,
                                                {dq.data(), p.K, B}, {mask.data(), p.K, B}, pool);
      EXPECT_EQ(mask, DrawnMaskOf(p, source, config));
      std::vector<double> dq_ref(p.q.size());
      const PbacLossTerms r = ref::PbacLoss(p.qd(), p.yd(), mask, p.K, B, config, dq_ref);
      ExpectSameAsReference(f, dq, r, dq_ref, p.K, B);
      std::vector<float> dq_explicit(p.q.size());
      const PbacLossTerms e = PbacLoss(p.qv(), p.yv(), {mask.data(), p.K, B}, config,
                                       {dq_explicit.data(), p.K, B});
      EXPECT_TRUE(SameBytes(f, e));
      EXPECT_TRUE(SameBytes(dq, dq_explicit));
    }
  }
}

// dq, of the kernel and of the reference, against central differences of the reference's loss
// with the same switches, for each switch setting, explicit and drawn masks. Column 6 has q = 0
// for every critic: v = 0 under any mask, and a perturbation of size h moves it to O(h²), far
// below c, so it stays clamped; every other column is asserted to be far above c, so that no
// difference crosses the clamp.
TEST(PbacLossSwitches, GradientMatchesFiniteDifferencesForEverySwitch) {
  PbacLossConfig base;
  base.gamma = 0.9;
  base.prior_variance = 0.7;
  constexpr int64_t B = 7;
  const double h = 1e-6;
  for (int64_t K = 3; K <= 5; ++K) {
    for (const bool drawn : {false, true}) {
      Problem p = RandomProblem(K, B, 30 + static_cast<uint64_t>(K), 0.7);
      for (int64_t k = 0; k < K; ++k) p.q[static_cast<size_t>(k * B + 6)] = 0.0f;
      if (drawn) {
        BootstrapMaskSource source = MaskSource(15);
        source.rate = 0.3;
        p.mask = DrawnMaskOf(p, source, base);
      }
      const std::vector<double> y = p.yd();
      std::vector<double> q = p.qd();
      // The case is what the test needs: masked-out entries, and every column but 6 far from c.
      ASSERT_GT(std::count(p.mask.begin(), p.mask.end(), uint8_t{0}), 0);
      auto mq = [&](int64_t k, int64_t b) {
        const size_t i = static_cast<size_t>(k * B + b);
        return p.mask[i] != 0 ? q[i] : 0.0;
      };
      for (int64_t b = 0; b < B; ++b) {
        double mean = 0.0, ss = 0.0;
        for (int64_t k = 0; k < K; ++k) mean += mq(k, b) / static_cast<double>(K);
        for (int64_t k = 0; k < K; ++k) {
          const double d = mq(k, b) - mean;
          ss += d * d;
        }
        const double v = ss / static_cast<double>(K - 1);
        if (b == 6) {
          ASSERT_EQ(v, 0.0);
        } else {
          ASSERT_GT(v, 1e3 * base.variance_clamp) << "K=" << K << " b=" << b;
        }
      }
      for (const Switches s : kEverySwitch) {
        SCOPED_TRACE(testing::Message() << "K=" << K << " drawn=" << drawn << " " << Name(s));
        const PbacLossConfig config = WithSwitches(base, s);
        std::vector<double> dq_ref(q.size()), scratch(q.size());
        const PbacLossTerms r = ref::PbacLoss(q, y, p.mask, K, B, config, dq_ref);
        EXPECT_EQ(r.num_clamped, 1);
        std::vector<float> dq(q.size());
        PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq.data(), K, B});
        for (size_t i = 0; i < q.size(); ++i) {
          const double q0 = q[i];
          q[i] = q0 + h;
          const double plus = ref::PbacLoss(q, y, p.mask, K, B, config, scratch).loss;
          q[i] = q0 - h;
          const double minus = ref::PbacLoss(q, y, p.mask, K, B, config, scratch).loss;
          q[i] = q0;
          const double fd = (plus - minus) / (2.0 * h);
          EXPECT_NEAR(dq_ref[i], fd, 1e-8) << "i=" << i;
          EXPECT_NEAR(dq[i], fd, 1e-8 + 0x1.0p-23 * std::abs(fd)) << "i=" << i;
          if (p.mask[i] == 0) {
            EXPECT_EQ(dq_ref[i], 0.0) << "i=" << i;
            EXPECT_EQ(dq[i], 0.0f) << "i=" << i;
          }
        }
      }
    }
  }
}

// A disabled term changes the loss by exactly that term, and changes no reported term.
TEST(PbacLossSwitches, DisabledTermChangesTheLossByExactlyThatTerm) {
  PbacLossConfig base;
  const Problem p = RandomProblem(10, 256, 16);
  std::vector<float> dq(p.q.size());
  std::vector<double> dq_ref(p.q.size());
  const PbacLossTerms f0 = PbacLoss(p.qv(), p.yv(), p.mv(), base, {dq.data(), p.K, p.B});
  const PbacLossTerms r0 = ref::PbacLoss(p.qd(), p.yd(), p.mask, p.K, p.B, base, dq_ref);
  EXPECT_EQ(f0.loss, f0.emp + f0.kl_term + f0.var_offset);
  EXPECT_EQ(r0.loss, r0.emp + r0.kl_term + r0.var_offset);
  // Neither term is negligible here, so a switch that did nothing would show.
  ASSERT_GT(std::abs(f0.kl_term), 1e-3);
  ASSERT_GT(std::abs(f0.var_offset), 1e-3);
  for (const Switches s : kEverySwitch) {
    SCOPED_TRACE(Name(s));
    const PbacLossConfig config = WithSwitches(base, s);
    for (const bool oracle : {false, true}) {
      const PbacLossTerms all = oracle ? r0 : f0;
      const PbacLossTerms t =
          oracle ? ref::PbacLoss(p.qd(), p.yd(), p.mask, p.K, p.B, config, dq_ref)
                 : PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq.data(), p.K, p.B});
      // The reported terms are the same bytes whatever the switches.
      EXPECT_EQ(std::memcmp(&t.emp, &all.emp, sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(&t.kl_term, &all.kl_term, sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(&t.var_offset, &all.var_offset, sizeof(double)), 0);
      EXPECT_EQ(t.num_clamped, all.num_clamped);
      // loss is the left-to-right sum of the enabled terms.
      double enabled = t.emp;
      if (s.kl_term) enabled += t.kl_term;
      if (s.var_offset) enabled += t.var_offset;
      EXPECT_EQ(std::memcmp(&t.loss, &enabled, sizeof(double)), 0) << t.loss << " vs " << enabled;
      const double dropped =
          (s.kl_term ? 0.0 : all.kl_term) + (s.var_offset ? 0.0 : all.var_offset);
      EXPECT_NEAR(all.loss - t.loss, dropped, 1e-14) << "oracle=" << oracle;
    }
  }
  // The spec's test vector (§2.3 table): L without kl_term = emp + var_offset, and so on.
  const Problem spec = SpecProblem();
  const std::vector<double> qd = {1.0, 2.0, 1.5, 1.0, 0.5, 3.0};
  const std::vector<double> yd = {1.2, 2.5, 1.4, 1.5, 0.9, 2.0};
  const double emp = 0.2166666667, kl = 0.0178320675, var = -0.1510830813;
  for (const Switches s : kEverySwitch) {
    SCOPED_TRACE(Name(s));
    const PbacLossConfig config = WithSwitches(base, s);
    const double expected = emp + (s.kl_term ? kl : 0.0) + (s.var_offset ? var : 0.0);
    std::vector<double> dq6(6);
    EXPECT_NEAR(ref::PbacLoss(qd, yd, spec.mask, 3, 2, config, dq6).loss, expected, 1e-9);
    std::vector<float> dqf(6);
    EXPECT_NEAR(PbacLoss(spec.qv(), spec.yv(), spec.mv(), config, {dqf.data(), 3, 2}).loss,
                expected, 1e-7);
  }
}

// A disabled term injects no NaN or inf into dq, and leaves nothing of itself behind: with every
// column clamped (an all-zero mask) and with all critics equal (v = 0, unmasked).
TEST(PbacLossSwitches, DisabledTermsLeaveNoTraceInDq) {
  PbacLossConfig base;
  Problem zero = RandomProblem(10, 256, 17);
  std::fill(zero.mask.begin(), zero.mask.end(), uint8_t{0});
  Problem equal = RandomProblem(3, 5, 18);
  std::fill(equal.mask.begin(), equal.mask.end(), uint8_t{1});
  for (size_t i = 0; i < equal.q.size(); ++i) equal.q[i] = 2.0f;  // v = 0 everywhere
  for (const Switches s : kEverySwitch) {
    SCOPED_TRACE(Name(s));
    const PbacLossConfig config = WithSwitches(base, s);
    std::vector<float> dq(zero.q.size(), 123.0f);
    const PbacLossTerms t = PbacLoss(zero.qv(), zero.yv(), zero.mv(), config,
                                     {dq.data(), zero.K, zero.B});
    for (float g : dq) ASSERT_EQ(g, 0.0f);
    EXPECT_EQ(t.num_clamped, 256);
    EXPECT_TRUE(std::isfinite(t.kl_term) && std::isfinite(t.var_offset));
    if (!s.kl_term && !s.var_offset) {
      EXPECT_EQ(t.loss, 0.0);  // emp = 0 and nothing else enabled
    }
    // All critics equal: only emp and (with kl_term) the prior term have a gradient.
    std::vector<float> dqe(equal.q.size());
    PbacLoss(equal.qv(), equal.yv(), equal.mv(), config, {dqe.data(), equal.K, equal.B});
    for (int64_t b = 0; b < equal.B; ++b) {
      double ybar = 0.0;
      for (int64_t k = 0; k < equal.K; ++k) {
        ybar += equal.y[static_cast<size_t>(k * equal.B + b)] / 3.0;
      }
      for (int64_t k = 0; k < equal.K; ++k) {
        const size_t i = static_cast<size_t>(k * equal.B + b);
        const double expected = 2.0 / 15.0 * (2.0 - equal.y[i]) +
                                (s.kl_term ? 1.0 / 15.0 * (2.0 - ybar) : 0.0);
        ASSERT_TRUE(std::isfinite(dqe[i]));
        EXPECT_NEAR(dqe[i], expected, 1e-6 * std::abs(expected) + 1e-12) << i;
      }
    }
  }
}

TEST(PbacLoss, RejectsBadShapes) {
  const Problem p = RandomProblem(1, 4, 12);
  std::vector<float> dq(4);
  PbacLossConfig config;
  EXPECT_THROW(PbacLoss(p.qv(), p.yv(), p.mv(), config, {dq.data(), 1, 4}), core::Error);
  const Problem p2 = RandomProblem(3, 4, 12);
  std::vector<float> dq2(12);
  EXPECT_THROW(PbacLoss(p2.qv(), {p2.y.data(), 3, 3}, p2.mv(), config, {dq2.data(), 3, 4}),
               core::Error);
}

}  // namespace
}  // namespace pbac::kernels
