// Matrix products with one tiny dimension (<= kSmallDim), for kernels::Gemm: the first and last
// layers of the networks (a handful of inputs or outputs), where oneDNN's per-call set-up and
// its blocking for large tiles cost more than the arithmetic (a 100 x 2 x 128 product took it
// 3.2 µs, 16 GFLOP/s). Written once over the Simd vocabulary and compiled per ISA, like
// ensemble_mlp_member.inc; nothing may be included here.
//
// Two loops cover every case:
//   Dots: C[i, j] = Σ_p A[i, p]·B[j, p] with A and B row-major (dot products along p, lane
//         partial sums added in a fixed order): for few output columns.
//   Axpy: C[i, :] = Σ_p coef(i, p)·B[p, :] with B row-major (FMA chains in p order, vectors
//         along the output row): for a short inner dimension or few output rows.
// With `accumulate` (GemmAccumulate) Dots adds its sum to C, and Axpy's chains start from C.
// Each output element's arithmetic depends only on the shape, never on addresses or threads.

constexpr int kSmallDim = 8;
// GemmAccumulate with an inner dimension up to this also takes Axpy, whose chains continue from
// C in p order: when C holds one chain over the first part of a split inner dimension (as our
// loops, and oneDNN's AVX-512 kernels at the networks' first layers, compute it), the result
// has the bits of one product over the whole dimension. The critics' first layer splits its
// input into states and actions this way (kernels/ensemble_mlp.h).
constexpr int kAccumulateInnerDim = 32;
constexpr int kMaxPacked = 8 * 2048;  // floats of a packed operand (on the stack)

// C[i, j] (+)= Σ_p A[i·lda + p]·B[j·ldb + p], i < m, j < n, p < k. Four rows at a time share
// each load of B.
inline void Dots(bool accumulate, int m, int n, int k, const float* a, int lda, const float* b,
                 int ldb, float* c, int ldc) {
  auto put = [&](int64_t at, float sum) { c[at] = accumulate ? c[at] + sum : sum; };
  constexpr int L = Simd::kLanes;
  int i = 0;
  for (; i + 4 <= m; i += 4) {
    const float* a0 = a + int64_t{i} * lda;
    for (int j = 0; j < n; ++j) {
      const float* bj = b + int64_t{j} * ldb;
      typename Simd::V s0 = Simd::Zero(), s1 = Simd::Zero(), s2 = Simd::Zero(), s3 = Simd::Zero();
      for (int p = 0; p < k; p += L) {
        const int count = BlockCount(k, p);
        const typename Simd::V bv = LoadN(bj + p, count);
        s0 = Simd::Fmadd(LoadN(a0 + p, count), bv, s0);
        s1 = Simd::Fmadd(LoadN(a0 + lda + p, count), bv, s1);
        s2 = Simd::Fmadd(LoadN(a0 + 2 * int64_t{lda} + p, count), bv, s2);
        s3 = Simd::Fmadd(LoadN(a0 + 3 * int64_t{lda} + p, count), bv, s3);
      }
      put(int64_t{i} * ldc + j, Simd::ReduceAdd(s0));
      put(int64_t{i + 1} * ldc + j, Simd::ReduceAdd(s1));
      put(int64_t{i + 2} * ldc + j, Simd::ReduceAdd(s2));
      put(int64_t{i + 3} * ldc + j, Simd::ReduceAdd(s3));
    }
  }
  for (; i < m; ++i) {
    const float* ai = a + int64_t{i} * lda;
    for (int j = 0; j < n; ++j) {
      const float* bj = b + int64_t{j} * ldb;
      typename Simd::V s = Simd::Zero();
      for (int p = 0; p < k; p += L) {
        const int count = BlockCount(k, p);
        s = Simd::Fmadd(LoadN(ai + p, count), LoadN(bj + p, count), s);
      }
      put(int64_t{i} * ldc + j, Simd::ReduceAdd(s));
    }
  }
}

// C[i·ldc + j] (+)= Σ_p coef[i·ci + p·cp]·B[p·ldb + j], i < m, j < n, p < k: vectors along j,
// four at a time (independent FMA chains), each chain in p order.
inline void Axpy(bool accumulate, int m, int n, int k, const float* coef, int64_t ci, int64_t cp,
                 const float* b, int ldb, float* c, int ldc) {
  constexpr int L = Simd::kLanes;
  const auto start = [&](const float* at) { return accumulate ? Simd::Load(at) : Simd::Zero(); };
  for (int i = 0; i < m; ++i) {
    const float* coef_i = coef + i * ci;
    float* ci_row = c + int64_t{i} * ldc;
    int j = 0;
    for (; j + 4 * L <= n; j += 4 * L) {
      typename Simd::V s0 = start(ci_row + j), s1 = start(ci_row + j + L),
                       s2 = start(ci_row + j + 2 * L), s3 = start(ci_row + j + 3 * L);
      for (int p = 0; p < k; ++p) {
        const typename Simd::V x = Simd::Set1(coef_i[p * cp]);
        const float* bp = b + int64_t{p} * ldb + j;
        s0 = Simd::Fmadd(x, Simd::Load(bp), s0);
        s1 = Simd::Fmadd(x, Simd::Load(bp + L), s1);
        s2 = Simd::Fmadd(x, Simd::Load(bp + 2 * L), s2);
        s3 = Simd::Fmadd(x, Simd::Load(bp + 3 * L), s3);
      }
      Simd::Store(ci_row + j, s0);
      Simd::Store(ci_row + j + L, s1);
      Simd::Store(ci_row + j + 2 * L, s2);
      Simd::Store(ci_row + j + 3 * L, s3);
    }
    for (; j < n; j += L) {
      const int count = BlockCount(n, j);
      typename Simd::V s = accumulate ? LoadN(ci_row + j, count) : Simd::Zero();
      for (int p = 0; p < k; ++p) {
        s = Simd::Fmadd(Simd::Set1(coef_i[p * cp]), LoadN(b + int64_t{p} * ldb + j, count),
                        s);
      }
      StoreN(ci_row + j, s, count);
    }
  }
}

// out[c·rows + r] = in[r·ld + c]: a [rows x cols] block transposed into a packed [cols x rows].
inline void PackTransposed(int rows, int cols, const float* in, int ld, float* out) {
  for (int r = 0; r < rows; ++r) {
    for (int col = 0; col < cols; ++col) out[int64_t{col} * rows + r] = in[int64_t{r} * ld + col];
  }
}

// kernels::Gemm's contract (row-major, C overwritten) for shapes with a dimension of at most
// kSmallDim; returns false, touching nothing, for every other shape.
bool SmallGemm(bool trans_a, bool trans_b, bool accumulate, int m, int n, int k, const float* a,
               int lda, const float* b, int ldb, float* c, int ldc) {
  float packed[kMaxPacked];
  if (!trans_a && !trans_b) {  // C = A·B, A [m x k], B [k x n]
    if (k <= kSmallDim) {
      Axpy(accumulate, m, n, k, a, lda, 1, b, ldb, c, ldc);
      return true;
    }
    if (n <= kSmallDim && int64_t{n} * k <= kMaxPacked) {
      PackTransposed(k, n, b, ldb, packed);  // Bᵀ: [n x k]
      Dots(accumulate, m, n, k, a, lda, packed, k, c, ldc);
      return true;
    }
    return false;
  }
  if (!trans_a && trans_b) {  // C = A·Bᵀ, B stored [n x k]
    if (n <= kSmallDim) {
      Dots(accumulate, m, n, k, a, lda, b, ldb, c, ldc);
      return true;
    }
    if ((k <= kSmallDim || (accumulate && k <= kAccumulateInnerDim)) &&
        int64_t{n} * k <= kMaxPacked) {
      PackTransposed(n, k, b, ldb, packed);  // Bᵀ: [k x n]
      Axpy(accumulate, m, n, k, a, lda, 1, packed, n, c, ldc);
      return true;
    }
    return false;
  }
  if (trans_a && !trans_b) {  // C = Aᵀ·B, A stored [k x m], B [k x n]
    if (m <= kSmallDim) {
      Axpy(accumulate, m, n, k, a, 1, lda, b, ldb, c, ldc);
      return true;
    }
    if (n <= kSmallDim && int64_t{n} * m <= kMaxPacked) {
      // Cᵀ [n x m] = Bᵀ·A, rows along m, then transposed into C.
      Axpy(false, n, m, k, b, 1, ldb, a, lda, packed, m);
      for (int i = 0; i < m; ++i) {
        for (int j = 0; j < n; ++j) {
          float& out = c[int64_t{i} * ldc + j];
          out = accumulate ? out + packed[int64_t{j} * m + i] : packed[int64_t{j} * m + i];
        }
      }
      return true;
    }
    return false;
  }
  return false;  // Aᵀ·Bᵀ: not used by the kernels
}

