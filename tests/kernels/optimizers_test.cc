// kernels/optimizers.h: Adam against torch.optim.Adam's formula written out in double, every ISA
// path against the reference, tails (sizes 1, 7, 8, 9, 1000, 100003), threads; Polyak.
#include "kernels/optimizers.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "core/cpu_features.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ref/optimizers_ref.h"

namespace pbac::kernels {
namespace {

const int64_t kSizes[] = {1, 7, 8, 9, 1000, 100003};

std::vector<float> RandomVector(int64_t n, uint64_t seed, double lo, double hi) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, static_cast<uint64_t>(n));
  std::vector<float> x(static_cast<size_t>(n));
  for (auto& v : x) v = static_cast<float>(rng.Uniform(lo, hi));
  return x;
}

bool SameBytes(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

std::vector<core::Isa> AvailableIsas() {
  std::vector<core::Isa> out = {core::Isa::kScalar};
  if (OptimizerIsaAvailable(core::Isa::kAvx2Fma)) out.push_back(core::Isa::kAvx2Fma);
  if (OptimizerIsaAvailable(core::Isa::kAvx512)) out.push_back(core::Isa::kAvx512);
  return out;
}

// |a − b| in units of float ulps of the larger magnitude (with a floor, for values near 0).
double UlpDiff(float a, float b, float floor_magnitude) {
  const float mag = std::max({std::abs(a), std::abs(b), floor_magnitude});
  return std::abs(static_cast<double>(a) - static_cast<double>(b)) /
         static_cast<double>(std::nextafter(mag, INFINITY) - mag);
}

// ---- Adam vs the torch formula in double --------------------------------------------------------

TEST(Adam, KnownValuesAgainstTorchFormulaInDouble) {
  const AdamConfig config;  // lr 3e-4, β (0.9, 0.999), eps 1e-8
  std::vector<float> p = {0.5f, -1.25f, 2.0f, 0.0f, 3e-3f};
  const std::vector<std::vector<float>> grads = {{0.1f, -2.0f, 1e-3f, 0.0f, -5.0f},
                                                 {0.3f, 1.0f, -1e-3f, 1e-9f, -4.0f},
                                                 {-0.2f, 0.5f, 2e-3f, 0.0f, 6.0f},
                                                 {0.05f, -0.5f, 0.0f, -1e-9f, 1.0f}};
  // torch.optim.Adam (single tensor, no weight decay) in double:
  //   t += 1; m = β1 m + (1−β1) g; v = β2 v + (1−β2) g²;
  //   denom = sqrt(v)/sqrt(1−β2^t) + eps; p −= lr/(1−β1^t) · m/denom.
  std::vector<double> pd(p.begin(), p.end()), md(5, 0.0), vd(5, 0.0);
  AdamState state = MakeAdamState(5);
  for (size_t step = 0; step < grads.size(); ++step) {
    const double t = static_cast<double>(step + 1);
    for (size_t i = 0; i < 5; ++i) {
      const double g = grads[step][i];
      md[i] = 0.9 * md[i] + 0.1 * g;
      vd[i] = 0.999 * vd[i] + 0.001 * g * g;
      const double denom = std::sqrt(vd[i]) / std::sqrt(1.0 - std::pow(0.999, t)) + 1e-8;
      pd[i] -= 3e-4 / (1.0 - std::pow(0.9, t)) * md[i] / denom;
    }
    AdamStep(config, state, p, grads[step]);
    EXPECT_EQ(state.step, static_cast<int64_t>(step + 1));
    for (size_t i = 0; i < 5; ++i) {
      EXPECT_NEAR(p[i], pd[i], 1e-6 * std::max(std::abs(pd[i]), 1e-3)) << step << " " << i;
      EXPECT_NEAR(state.m[i], md[i], 1e-6 * std::abs(md[i]) + 1e-30) << step << " " << i;
      EXPECT_NEAR(state.v[i], vd[i], 1e-6 * std::abs(vd[i]) + 1e-30) << step << " " << i;
    }
  }
  // First step moves each parameter by ≈ lr·sign(g) (bias-corrected m/sqrt(v) = ±1).
  std::vector<float> q = {1.0f, 1.0f};
  AdamState s = MakeAdamState(2);
  AdamStep(config, s, q, std::vector<float>{0.5f, -0.01f});
  EXPECT_NEAR(q[0], 1.0 - 3e-4, 1e-7);
  EXPECT_NEAR(q[1], 1.0 + 3e-4, 1e-7);
}

TEST(Adam, Coefficients) {
  AdamConfig config;
  config.lr = 1e-3;
  const AdamCoefficients c1 = MakeAdamCoefficients(config, 1);
  EXPECT_EQ(c1.step_size, static_cast<float>(1e-3 / (1.0 - 0.9)));
  EXPECT_EQ(c1.bias_correction2_sqrt, static_cast<float>(std::sqrt(1.0 - 0.999)));
  EXPECT_EQ(c1.one_minus_beta1, static_cast<float>(1.0 - 0.9));
  EXPECT_EQ(c1.one_minus_beta2, static_cast<float>(1.0 - 0.999));
  EXPECT_EQ(c1.eps, 1e-8f);
  const AdamCoefficients c100 = MakeAdamCoefficients(config, 100);
  EXPECT_EQ(c100.step_size, static_cast<float>(1e-3 / (1.0 - std::pow(0.9, 100.0))));
  EXPECT_THROW(MakeAdamCoefficients(config, 0), core::Error);
}

// ---- ISA paths vs reference, tails --------------------------------------------------------------

// The vector paths take the same operations per element, so AVX2 and AVX-512 agree bit for bit
// (the contract in kernels/optimizers.h), tails included.
TEST(Optimizers, VectorIsasGiveTheSameBytes) {
  if (!OptimizerIsaAvailable(core::Isa::kAvx2Fma) || !OptimizerIsaAvailable(core::Isa::kAvx512)) {
    GTEST_SKIP() << "needs both AVX2 and AVX-512";
  }
  const AdamConfig config;
  for (int64_t n : kSizes) {
    const std::vector<float> p0 = RandomVector(n, 3, -1.0, 1.0), g = RandomVector(n, 4, -1.0, 1.0);
    std::vector<float> p_avx2 = p0, p_avx512 = p0, t_avx2 = g, t_avx512 = g;
    AdamState s_avx2 = MakeAdamState(n), s_avx512 = MakeAdamState(n);
    for (int step = 1; step <= 3; ++step) {
      const AdamCoefficients c = MakeAdamCoefficients(config, step);
      AdamUpdate(core::Isa::kAvx2Fma, c, p_avx2.data(), g.data(), s_avx2.m.data(),
                 s_avx2.v.data(), n);
      AdamUpdate(core::Isa::kAvx512, c, p_avx512.data(), g.data(), s_avx512.m.data(),
                 s_avx512.v.data(), n);
      PolyakUpdate(core::Isa::kAvx2Fma, 0.005f, 0.995f, p_avx2.data(), t_avx2.data(), n);
      PolyakUpdate(core::Isa::kAvx512, 0.005f, 0.995f, p_avx512.data(), t_avx512.data(), n);
    }
    EXPECT_TRUE(SameBytes(p_avx2, p_avx512)) << n;
    EXPECT_TRUE(SameBytes(s_avx2.m, s_avx512.m)) << n;
    EXPECT_TRUE(SameBytes(s_avx2.v, s_avx512.v)) << n;
    EXPECT_TRUE(SameBytes(t_avx2, t_avx512)) << n;
  }
}

TEST(Adam, EveryIsaMatchesReference) {
  const AdamConfig config;
  for (int64_t n : kSizes) {
    const std::vector<float> p0 = RandomVector(n, 1, -1.0, 1.0);
    AdamState ref_state = MakeAdamState(n);
    std::vector<float> ref_p = p0;
    std::vector<std::vector<float>> isa_p(AvailableIsas().size(), p0);
    std::vector<AdamState> isa_state(AvailableIsas().size(), MakeAdamState(n));
    for (int step = 0; step < 5; ++step) {
      // Gradients of mixed scale, some exactly zero.
      std::vector<float> g = RandomVector(n, 10 + static_cast<uint64_t>(step), -1.0, 1.0);
      for (size_t i = 0; i < g.size(); i += 7) g[i] *= 1e-6f;
      for (size_t i = 3; i < g.size(); i += 11) g[i] = 0.0f;
      ref::AdamStep(config, ref_state, ref_p, g);
      for (size_t k = 0; k < AvailableIsas().size(); ++k) {
        AdamState& s = isa_state[k];
        ++s.step;
        AdamUpdate(AvailableIsas()[k], MakeAdamCoefficients(config, s.step), isa_p[k].data(),
                   g.data(), s.m.data(), s.v.data(), n);
      }
    }
    for (size_t k = 0; k < AvailableIsas().size(); ++k) {
      SCOPED_TRACE(testing::Message() << "n=" << n << " isa=" << core::IsaName(AvailableIsas()[k]));
      double worst_p = 0.0, worst_m = 0.0, worst_v = 0.0;
      for (size_t i = 0; i < static_cast<size_t>(n); ++i) {
        worst_p = std::max(worst_p, UlpDiff(isa_p[k][i], ref_p[i], 1e-3f));
        // m: in ulps of the gradient scale (its two terms can cancel); v: relative (a sum of
        // non-negative terms).
        worst_m = std::max(worst_m, UlpDiff(isa_state[k].m[i], ref_state.m[i], 0.25f));
        worst_v = std::max(worst_v, UlpDiff(isa_state[k].v[i], ref_state.v[i], 1e-30f));
      }
      EXPECT_LE(worst_p, 4.0);
      EXPECT_LE(worst_m, 4.0);
      EXPECT_LE(worst_v, 4.0);
      EXPECT_EQ(isa_state[k].step, ref_state.step);
    }
  }
}

TEST(Adam, ResultDoesNotDependOnPositionOrChunking) {
  // Each element takes the same instructions in the SIMD body and the tail, so running on a
  // shifted sub-array, or through a pool, gives the same bits.
  const AdamConfig config;
  const int64_t n = 100003;
  const std::vector<float> p0 = RandomVector(n, 2, -1.0, 1.0);
  const std::vector<float> g = RandomVector(n, 3, -1.0, 1.0);
  for (core::Isa isa : AvailableIsas()) {
    const AdamCoefficients c = MakeAdamCoefficients(config, 3);
    std::vector<float> p_full = p0, m_full(n, 0.01f), v_full(n, 0.02f);
    AdamUpdate(isa, c, p_full.data(), g.data(), m_full.data(), v_full.data(), n);
    for (int64_t offset : {1, 3, 5, 8}) {
      std::vector<float> p = p0, m(n, 0.01f), v(n, 0.02f);
      AdamUpdate(isa, c, p.data() + offset, g.data() + offset, m.data() + offset,
                 v.data() + offset, n - offset);
      AdamUpdate(isa, c, p.data(), g.data(), m.data(), v.data(), offset);
      EXPECT_TRUE(SameBytes(p, p_full)) << core::IsaName(isa) << " offset " << offset;
      EXPECT_TRUE(SameBytes(m, m_full));
      EXPECT_TRUE(SameBytes(v, v_full));
    }
  }
  // Pool vs no pool, any thread count.
  AdamState s0 = MakeAdamState(n);
  std::vector<float> p_serial = p0;
  AdamStep(config, s0, p_serial, g);
  AdamStep(config, s0, p_serial, g);
  for (int threads : {1, 2, 4}) {
    core::ThreadPool pool(threads);
    AdamState s = MakeAdamState(n);
    std::vector<float> p = p0;
    AdamStep(config, s, p, g, pool);
    AdamStep(config, s, p, g, pool);
    EXPECT_TRUE(SameBytes(p, p_serial)) << threads;
    EXPECT_TRUE(SameBytes(s.m, s0.m));
    EXPECT_TRUE(SameBytes(s.v, s0.v));
    EXPECT_EQ(s.step, 2);
  }
}

TEST(Adam, StateIsPlainDataForCheckpoints) {
  const AdamConfig config;
  const int64_t n = 33;
  std::vector<float> p = RandomVector(n, 4, -1.0, 1.0);
  AdamState s = MakeAdamState(n);
  EXPECT_EQ(s.step, 0);
  EXPECT_EQ(s.m, std::vector<float>(n, 0.0f));
  for (int i = 0; i < 3; ++i) AdamStep(config, s, p, RandomVector(n, 20 + i, -1, 1));
  // "Checkpoint": copy params and state; both continuations agree bit for bit.
  AdamState saved = s;
  std::vector<float> p_saved = p;
  const std::vector<float> g = RandomVector(n, 30, -1, 1);
  AdamStep(config, s, p, g);
  AdamStep(config, saved, p_saved, g);
  EXPECT_TRUE(SameBytes(p, p_saved));
  EXPECT_EQ(saved.step, 4);
}

TEST(Adam, RejectsMismatchedSizes) {
  const AdamConfig config;
  AdamState s = MakeAdamState(4);
  std::vector<float> p(4), g(5);
  EXPECT_THROW(AdamStep(config, s, p, g), core::Error);
  EXPECT_EQ(s.step, 0);
}

// ---- Polyak ------------------------------------------------------------------------------------

TEST(Polyak, ExactValues) {
  // τ = 0.25 on multiples of 1/8: (0.75·t + 0.25·o) is exact in float, FMA or not.
  for (int64_t n : kSizes) {
    std::vector<float> online(static_cast<size_t>(n)), target(static_cast<size_t>(n)),
        expected(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) {
      online[i] = static_cast<float>((i % 97) - 48) / 8.0f;
      target[i] = static_cast<float>((i * 7 % 61) - 30) / 8.0f;
      expected[i] = static_cast<float>(0.75 * target[i] + 0.25 * online[i]);
    }
    for (core::Isa isa : AvailableIsas()) {
      std::vector<float> t = target;
      PolyakUpdate(isa, 0.25f, 0.75f, online.data(), t.data(), n);
      EXPECT_TRUE(SameBytes(t, expected)) << n << " " << core::IsaName(isa);
    }
    std::vector<float> t = target;
    PolyakUpdate(0.25, online, t);
    EXPECT_TRUE(SameBytes(t, expected));
    t = target;
    ref::PolyakUpdate(0.25, online, t);
    EXPECT_TRUE(SameBytes(t, expected));
  }
  // τ = 1 copies, τ = 0 keeps.
  std::vector<float> online = RandomVector(9, 5, -1, 1), target = RandomVector(9, 6, -1, 1);
  std::vector<float> t = target;
  PolyakUpdate(1.0, online, t);
  EXPECT_TRUE(SameBytes(t, online));
  t = target;
  PolyakUpdate(0.0, online, t);
  EXPECT_TRUE(SameBytes(t, target));
}

TEST(Polyak, EveryIsaMatchesReferenceAndThreads) {
  const double tau = 0.005;
  for (int64_t n : kSizes) {
    const std::vector<float> online = RandomVector(n, 7, -2, 2);
    const std::vector<float> target = RandomVector(n, 8, -2, 2);
    std::vector<float> ref_t = target;
    for (int i = 0; i < 3; ++i) ref::PolyakUpdate(tau, online, ref_t);
    // The formula in double, for scale.
    for (int64_t i = 0; i < n; ++i) {
      double x = target[i];
      for (int r = 0; r < 3; ++r) x = (1.0 - tau) * x + tau * online[i];
      ASSERT_NEAR(ref_t[i], x, 4e-7 * std::max(std::abs(x), 1.0));
    }
    for (core::Isa isa : AvailableIsas()) {
      std::vector<float> t = target;
      for (int i = 0; i < 3; ++i) {
        PolyakUpdate(isa, static_cast<float>(tau), static_cast<float>(1.0 - tau), online.data(),
                     t.data(), n);
      }
      double worst = 0.0;
      // In ulps of the value scale (2): the two products can cancel.
      for (int64_t i = 0; i < n; ++i) worst = std::max(worst, UlpDiff(t[i], ref_t[i], 2.0f));
      EXPECT_LE(worst, 2.0) << n << " " << core::IsaName(isa);
    }
    std::vector<float> serial = target;
    PolyakUpdate(tau, online, serial);
    for (int threads : {1, 2, 4}) {
      core::ThreadPool pool(threads);
      std::vector<float> t = target;
      PolyakUpdate(tau, online, t, pool);
      EXPECT_TRUE(SameBytes(t, serial)) << n << " threads " << threads;
    }
  }
}

}  // namespace
}  // namespace pbac::kernels
