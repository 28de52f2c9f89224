// kernels/gemm.h against a double-precision reference, for every transposition the kernels use
// and shapes on both sides of the small-dimension path (<= 8) and oneDNN's; results independent
// of buffer alignment and of the calling thread; padded leading dimensions respected.
#include "kernels/gemm.h"

#include <cmath>
#include <cstring>
#include <thread>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "core/cpu_features.h"
#include "core/rng.h"
#include "kernels/kernel_isas.h"

namespace pbac::kernels {
namespace {

struct Case {
  Op op_a, op_b;
  int m, n, k;
};

std::vector<float> Random(size_t n, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 0);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.Uniform(-1.0, 1.0));
  return v;
}

// Stored shapes: op(A) = A [m x k] or Aᵀ with A [k x m]; likewise B. Leading dimensions are the
// row lengths plus `pad`.
struct Operands {
  int lda, ldb, ldc;
  std::vector<float> a, b;
};
Operands MakeOperands(const Case& c, int pad, uint64_t seed) {
  const int a_rows = c.op_a == Op::kNone ? c.m : c.k, a_cols = c.op_a == Op::kNone ? c.k : c.m;
  const int b_rows = c.op_b == Op::kNone ? c.k : c.n, b_cols = c.op_b == Op::kNone ? c.n : c.k;
  Operands o{a_cols + pad, b_cols + pad, c.n + pad, {}, {}};
  o.a = Random(size_t(a_rows) * size_t(o.lda), seed);
  o.b = Random(size_t(b_rows) * size_t(o.ldb), seed + 1);
  return o;
}

double RefEntry(const Case& c, const Operands& o, int i, int j) {
  double sum = 0;
  for (int p = 0; p < c.k; ++p) {
    const float a = c.op_a == Op::kNone ? o.a[size_t(i) * o.lda + p] : o.a[size_t(p) * o.lda + i];
    const float b = c.op_b == Op::kNone ? o.b[size_t(p) * o.ldb + j] : o.b[size_t(j) * o.ldb + p];
    sum += double(a) * double(b);
  }
  return sum;
}

std::vector<Case> Cases() {
  std::vector<Case> cases;
  const std::vector<std::tuple<int, int, int>> shapes = {
      {1, 1, 1},    {5, 3, 7},     {100, 1, 128}, {100, 2, 128}, {100, 64, 4},  {64, 4, 100},
      {4, 128, 100}, {100, 4, 64}, {9, 9, 9},     {33, 17, 65},  {256, 256, 14}, {100, 64, 128},
      {64, 128, 100}, {256, 512, 256}};
  for (auto [m, n, k] : shapes) {
    for (Op op_a : {Op::kNone, Op::kTranspose}) {
      for (Op op_b : {Op::kNone, Op::kTranspose}) {
        if (op_a == Op::kTranspose && op_b == Op::kTranspose) continue;  // not used
        cases.push_back({op_a, op_b, m, n, k});
      }
    }
  }
  return cases;
}

TEST(Gemm, MatchesDoubleReference) {
  uint64_t seed = 1;
  for (const Case& c : Cases()) {
    for (int pad : {0, 3}) {
      SCOPED_TRACE(testing::Message() << "m=" << c.m << " n=" << c.n << " k=" << c.k << " ta="
                                      << (c.op_a == Op::kTranspose) << " tb="
                                      << (c.op_b == Op::kTranspose) << " pad=" << pad);
      const Operands o = MakeOperands(c, pad, seed += 2);
      std::vector<float> out(size_t(c.m) * o.ldc, 12345.0f);
      Gemm(c.op_a, c.op_b, c.m, c.n, c.k, o.a.data(), o.lda, o.b.data(), o.ldb, out.data(), o.ldc);
      double worst = 0;
      for (int i = 0; i < c.m; ++i) {
        for (int j = 0; j < c.n; ++j) {
          // float accumulation of k products of magnitude <= 1: error ~ k·eps.
          const double tol = 1e-6 * (4.0 + c.k);
          worst = std::max(worst, std::abs(out[size_t(i) * o.ldc + j] - RefEntry(c, o, i, j)) / tol);
        }
        for (int j = c.n; j < o.ldc; ++j) {
          ASSERT_EQ(out[size_t(i) * o.ldc + j], 12345.0f) << "wrote past column n at row " << i;
        }
      }
      EXPECT_LE(worst, 1.0);
    }
  }
}

// C += op(A)·op(B) on every shape and path (the small loops' chains started from C, oneDNN's
// beta = 1): C's start values plus the double reference.
TEST(Gemm, AccumulateAddsTheProductToC) {
  uint64_t seed = 1001;
  for (const Case& c : Cases()) {
    SCOPED_TRACE(testing::Message() << "m=" << c.m << " n=" << c.n << " k=" << c.k << " ta="
                                    << (c.op_a == Op::kTranspose) << " tb="
                                    << (c.op_b == Op::kTranspose));
    const Operands o = MakeOperands(c, 3, seed += 2);
    const std::vector<float> start = Random(size_t(c.m) * o.ldc, seed + 7);
    std::vector<float> out = start;
    GemmAccumulate(c.op_a, c.op_b, c.m, c.n, c.k, o.a.data(), o.lda, o.b.data(), o.ldb,
                   out.data(), o.ldc);
    double worst = 0;
    for (int i = 0; i < c.m; ++i) {
      for (int j = 0; j < c.n; ++j) {
        const size_t at = size_t(i) * o.ldc + j;
        const double tol = 1e-6 * (5.0 + c.k);
        worst = std::max(worst, std::abs(out[at] - (start[at] + RefEntry(c, o, i, j))) / tol);
      }
      for (int j = c.n; j < o.ldc; ++j) {
        const size_t at = size_t(i) * o.ldc + j;
        ASSERT_EQ(out[at], start[at]) << "wrote past column n at row " << i;
      }
    }
    EXPECT_LE(worst, 1.0);
  }
  std::vector<float> out(6, 2.5f);
  const float dummy = 0;
  GemmAccumulate(Op::kNone, Op::kTranspose, 2, 3, 0, &dummy, 1, &dummy, 1, out.data(), 3);
  for (float x : out) EXPECT_EQ(x, 2.5f) << "k = 0 adds nothing";
}

// A product over an inner dimension split in two, the second part accumulated, has the bits of
// one product over the whole when both take our loops (each entry one FMA chain in p order):
// the critics' first layer relies on it to add its action part to its state part.
TEST(Gemm, AccumulatingASplitInnerDimensionContinuesTheChain) {
  for (auto [m, n, k, split] : {std::tuple{100, 256, 8, 5}, {37, 64, 6, 3}, {256, 40, 4, 1}}) {
    const Case whole{Op::kNone, Op::kTranspose, m, n, k};
    const Operands o = MakeOperands(whole, 0, 77);
    std::vector<float> one(size_t(m) * n), two(one.size());
    Gemm(Op::kNone, Op::kTranspose, m, n, k, o.a.data(), o.lda, o.b.data(), o.ldb, one.data(), n);
    Gemm(Op::kNone, Op::kTranspose, m, n, split, o.a.data(), o.lda, o.b.data(), o.ldb,
         two.data(), n);
    GemmAccumulate(Op::kNone, Op::kTranspose, m, n, k - split, o.a.data() + split, o.lda,
                   o.b.data() + split, o.ldb, two.data(), n);
    EXPECT_EQ(one, two) << "m=" << m << " n=" << n << " k=" << k << " split=" << split;
  }
}

TEST(Gemm, ZeroInnerDimensionGivesZeros) {
  std::vector<float> out(6, std::nanf(""));
  const float dummy = 0;
  Gemm(Op::kNone, Op::kTranspose, 2, 3, 0, &dummy, 1, &dummy, 1, out.data(), 3);
  for (float x : out) EXPECT_EQ(x, 0.0f);
}

// Same bytes whatever the operands' alignment and whichever thread calls.
TEST(Gemm, IndependentOfAlignmentAndThread) {
  for (const Case& c : Cases()) {
    SCOPED_TRACE(testing::Message() << "m=" << c.m << " n=" << c.n << " k=" << c.k);
    const Operands o = MakeOperands(c, 0, 99);
    std::vector<float> base(size_t(c.m) * o.ldc);
    Gemm(c.op_a, c.op_b, c.m, c.n, c.k, o.a.data(), o.lda, o.b.data(), o.ldb, base.data(), o.ldc);
    for (int shift : {1, 3, 5}) {
      std::vector<float> a(o.a.size() + 8), b(o.b.size() + 8), out(base.size() + 8);
      std::memcpy(a.data() + shift, o.a.data(), o.a.size() * sizeof(float));
      std::memcpy(b.data() + 8 - shift, o.b.data(), o.b.size() * sizeof(float));
      Gemm(c.op_a, c.op_b, c.m, c.n, c.k, a.data() + shift, o.lda, b.data() + 8 - shift, o.ldb,
           out.data() + shift, o.ldc);
      EXPECT_EQ(std::memcmp(out.data() + shift, base.data(), base.size() * sizeof(float)), 0)
          << "shift " << shift;
    }
    std::vector<float> other(base.size());
    std::thread([&] {
      Gemm(c.op_a, c.op_b, c.m, c.n, c.k, o.a.data(), o.lda, o.b.data(), o.ldb, other.data(),
           o.ldc);
    }).join();
    EXPECT_EQ(std::memcmp(other.data(), base.data(), base.size() * sizeof(float)), 0);
  }
}

TEST(Gemm, NamesItsLibraryAndIsa) {
  EXPECT_EQ(std::string(GemmLibraryVersion()).rfind("oneDNN ", 0), 0u);
  EXPECT_FALSE(GemmIsaName().empty());
  EXPECT_NE(KernelIsaSummary().find(std::string(GemmIsaName())), std::string::npos);
  // The kernel families' ISAs follow the dispatch (PBAC_ISA in the per-ISA runs of this suite).
  const std::vector<KernelIsa> isas = KernelIsas();
  ASSERT_EQ(isas.size(), 4u);
  const bool scalar = core::ActiveIsa() == core::Isa::kScalar;
  const std::string active =
      scalar ? "generic (x86-64 baseline)" : std::string(core::IsaName(core::ActiveIsa()));
  EXPECT_EQ(isas[0].family, "ensemble_mlp");
  EXPECT_EQ(isas[0].isa, active);
  EXPECT_EQ(isas[1].family, "gemm");
  EXPECT_NE(isas[1].isa.find(std::string(GemmIsaName())), std::string::npos);
  EXPECT_EQ(isas[2].family, "optimizers");
  EXPECT_EQ(isas[2].isa, scalar ? "scalar" : active);
  if (core::ActiveIsa() == core::Isa::kAvx512) {
    EXPECT_EQ(std::string(GemmIsaName()), "avx512_core");
  } else if (core::ActiveIsa() == core::Isa::kAvx2Fma) {
    EXPECT_EQ(std::string(GemmIsaName()), "avx2");
  }
}

}  // namespace
}  // namespace pbac::kernels
