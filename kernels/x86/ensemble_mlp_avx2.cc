// Per-member forward/backward of the ensemble MLP on Eigen GEMMs with element-wise epilogues
// (bias, LayerNorm, activation) applied row by row right after each GEMM, compiled with
// -mavx2 -mfma (Eigen then uses 8-wide FMA GEMM kernels). Reached only when core::ActiveIsa()
// reports AVX2+FMA. Precondition (checked by EnsembleMlp): shapes valid, B <= max_batch.
//
// Eigen is included only in *_avx2.cc files: its GEMM templates are emitted as weak symbols, and
// instantiating them in TUs with different ISA flags would let the linker mix the two (an ODR
// violation that can run AVX2 code on a CPU without it). tests/layering_test.sh enforces this.
#include <immintrin.h>

#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "kernels/internal/ensemble_mlp_impl.h"

namespace pbac::kernels::internal::avx2 {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatrixMap = Eigen::Map<RowMatrix>;
using ConstMatrixMap = Eigen::Map<const RowMatrix>;

constexpr float kLayerNormEps = 1e-5f;

inline float* Normalized(const EnsembleMlpShape& s, const WorkspaceRefs& ws, int l, int k) {
  return ws.normalized + (int64_t{l} * s.num_members + k) * ws.max_batch * s.hidden_dim;
}
inline float* InvStd(const EnsembleMlpShape& s, const WorkspaceRefs& ws, int l, int k) {
  return ws.inv_std + (int64_t{l} * s.num_members + k) * ws.max_batch;
}
inline const float* MemberInput(const EnsembleMlpShape& s, const EnsembleInput& x, int k) {
  return x.mode == InputMode::kShared ? x.data : x.data + int64_t{k} * x.batch_size * s.in_dim;
}

// What one member task needs only while it runs: the activation matrix (the next Linear's
// input), the backward's two gradient buffers, and, for a forward without a cache, the hidden
// rows and their 1/std. It is per thread, not in the workspace, so that it stays in the core's
// L2 cache from one member to the next. Keeping every member's activations in the workspace
// (K·B·m·W floats per layer, 10 MB at K = 10, B = 256) made each epilogue store a cache miss:
// the critic forward ran 9 % over its GEMMs, against 0 % with this scratch (BM_CriticForward,
// in_dim 14, K = 10, B = 256). The backward rebuilds the activations from the cached hidden
// rows, which is exact: they are the same max() of the same floats. Grows to the largest task
// seen on that thread, never shrinks.
struct TaskScratch {
  std::vector<float> hidden, inv_std, activated, grad_a, grad_z;
};
TaskScratch& ScratchFor(const EnsembleMlpShape& s, int rows, int max_width) {
  thread_local TaskScratch scratch;
  auto at_least = [](std::vector<float>& v, size_t n) {
    if (v.size() < n) v.resize(n);
  };
  const size_t wide = size_t(rows) * max_width;
  at_least(scratch.hidden, size_t(rows) * s.hidden_dim);
  at_least(scratch.inv_std, size_t(rows));
  at_least(scratch.activated, wide);
  at_least(scratch.grad_a, wide);
  at_least(scratch.grad_z, wide);
  return scratch;
}

// Element-wise helpers are plain loops rather than Eigen expressions: Eigen's reductions peel to
// the destination's alignment, which makes results depend on where the caller's buffers happen
// to start. These loops add in a fixed order per element (no FMA contraction in ISO C++ mode),
// so outputs are byte-identical for any buffer alignment and thread count.
inline void AddBias(const float* bias, int n, float* z) {
  for (int j = 0; j < n; ++j) z[j] += bias[j];
}

// Sums of 8-lane partials in a fixed order: four accumulators over blocks of 32 floats, then
// blocks of 8, then the scalar tail, combined as ((a0 + a1) + (a2 + a3)) lane by lane. The order
// depends only on n, never on alignment or threads.
struct Lanes4 {
  __m256 a0 = _mm256_setzero_ps(), a1 = _mm256_setzero_ps(), a2 = _mm256_setzero_ps(),
         a3 = _mm256_setzero_ps();
  float Total(float tail) const {
    const __m256 v = _mm256_add_ps(_mm256_add_ps(a0, a1), _mm256_add_ps(a2, a3));
    alignas(32) float lanes[8];
    _mm256_store_ps(lanes, v);
    return (((lanes[0] + lanes[1]) + (lanes[2] + lanes[3])) +
            ((lanes[4] + lanes[5]) + (lanes[6] + lanes[7]))) + tail;
  }
};

// Applies f(j, acc) to each block of 8 starting at j (accumulating into one of four lanes),
// returning the first index of the scalar tail.
template <typename F>
inline int ForEachBlock8(int n, Lanes4& acc, F&& f) {
  int j = 0;
  for (; j + 32 <= n; j += 32) {
    acc.a0 = f(j, acc.a0);
    acc.a1 = f(j + 8, acc.a1);
    acc.a2 = f(j + 16, acc.a2);
    acc.a3 = f(j + 24, acc.a3);
  }
  for (; j + 8 <= n; j += 8) acc.a0 = f(j, acc.a0);
  return j;
}

// a = activation(h) for one row, h[j] = vec(z + j) for blocks of 8 and scalar(z[j]) for the
// tail (either may also rewrite z[j] in place). crelu writes [relu(h), relu(-h)] (2w values).
template <typename T, typename VecH, typename ScalarH>
inline void ActivateRow(const EnsembleMlpShape& s, int w, T* z, float* a, VecH&& vec,
                        ScalarH&& scalar) {
  const __m256 zero = _mm256_setzero_ps();
  int j = 0;
  if (s.activation == Activation::kCrelu) {
    for (; j + 8 <= w; j += 8) {
      const __m256 h = vec(z + j);
      _mm256_storeu_ps(a + j, _mm256_max_ps(h, zero));
      _mm256_storeu_ps(a + w + j, _mm256_max_ps(_mm256_sub_ps(zero, h), zero));
    }
    for (; j < w; ++j) {
      const float h = scalar(z[j]);
      a[j] = h > 0.0f ? h : 0.0f;
      a[w + j] = h < 0.0f ? -h : 0.0f;
    }
  } else {
    for (; j + 8 <= w; j += 8) _mm256_storeu_ps(a + j, _mm256_max_ps(vec(z + j), zero));
    for (; j < w; ++j) {
      const float h = scalar(z[j]);
      a[j] = h > 0.0f ? h : 0.0f;
    }
  }
}

// Bias, LayerNorm and activation over one row of z (in place), writing the next layer's input.
inline void HiddenEpilogueRow(const EnsembleMlpShape& s, const float* bias, float* z,
                              float* inv_std, float* a) {
  const int w = s.hidden_dim;
  if (s.layer_norm) {
    Lanes4 sum;
    int j = ForEachBlock8(w, sum, [&](int i, __m256 acc) {
      const __m256 v = _mm256_add_ps(_mm256_loadu_ps(z + i), _mm256_loadu_ps(bias + i));
      _mm256_storeu_ps(z + i, v);
      return _mm256_add_ps(acc, v);
    });
    float tail = 0;
    for (; j < w; ++j) {
      z[j] += bias[j];
      tail += z[j];
    }
    const float mean = sum.Total(tail) / static_cast<float>(w);
    const __m256 mean8 = _mm256_set1_ps(mean);
    Lanes4 sq;
    j = ForEachBlock8(w, sq, [&](int i, __m256 acc) {
      const __m256 c = _mm256_sub_ps(_mm256_loadu_ps(z + i), mean8);
      return _mm256_fmadd_ps(c, c, acc);
    });
    tail = 0;
    for (; j < w; ++j) tail += (z[j] - mean) * (z[j] - mean);
    const float r = 1.0f / std::sqrt(sq.Total(tail) / static_cast<float>(w) + kLayerNormEps);
    *inv_std = r;
    // Normalize and activate in one pass (z is kept: the backward reads the normalized row).
    const __m256 r8 = _mm256_set1_ps(r);
    ActivateRow(
        s, w, z, a,
        [&](float* src) {
          const __m256 h = _mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(src), mean8), r8);
          _mm256_storeu_ps(src, h);
          return h;
        },
        [&](float& x) { return x = (x - mean) * r; });
  } else {
    AddBias(bias, w, z);
    *inv_std = 1.0f;
    ActivateRow(s, w, z, a, [](float* src) { return _mm256_loadu_ps(src); },
                [](float& x) { return x; });
  }
}

// The activation of one cached hidden row (the next Linear's input), as the forward wrote it.
inline void ActivationRow(const EnsembleMlpShape& s, const float* h, float* a) {
  ActivateRow(s, s.hidden_dim, h, a, [](const float* src) { return _mm256_loadu_ps(src); },
              [](const float& x) { return x; });
}

// Activation and LayerNorm backward over one row: dz from da (the next Linear's input grad).
inline void HiddenBackwardRow(const EnsembleMlpShape& s, const float* h, float inv_std,
                              const float* da, float* dz) {
  const int w = s.hidden_dim;
  const bool crelu = s.activation == Activation::kCrelu;
  const __m256 zero = _mm256_setzero_ps();
  Lanes4 sum_dz, sum_dz_h;
  int j = 0;
  for (; j + 8 <= w; j += 8) {
    const __m256 hv = _mm256_loadu_ps(h + j);
    __m256 g = _mm256_and_ps(_mm256_cmp_ps(hv, zero, _CMP_GT_OQ), _mm256_loadu_ps(da + j));
    if (crelu) {
      g = _mm256_sub_ps(g, _mm256_and_ps(_mm256_cmp_ps(hv, zero, _CMP_LT_OQ),
                                         _mm256_loadu_ps(da + w + j)));
    }
    _mm256_storeu_ps(dz + j, g);
  }
  for (; j < w; ++j) {
    dz[j] = (h[j] > 0.0f ? da[j] : 0.0f) - (crelu && h[j] < 0.0f ? da[w + j] : 0.0f);
  }
  if (!s.layer_norm) return;
  j = ForEachBlock8(w, sum_dz, [&](int i, __m256 acc) {
    return _mm256_add_ps(acc, _mm256_loadu_ps(dz + i));
  });
  float tail = 0, tail_h = 0;
  for (int i = j; i < w; ++i) tail += dz[i];
  ForEachBlock8(w, sum_dz_h, [&](int i, __m256 acc) {
    return _mm256_fmadd_ps(_mm256_loadu_ps(dz + i), _mm256_loadu_ps(h + i), acc);
  });
  for (int i = j; i < w; ++i) tail_h += dz[i] * h[i];
  const float mean_dz = sum_dz.Total(tail) / static_cast<float>(w);
  const float mean_dz_h = sum_dz_h.Total(tail_h) / static_cast<float>(w);
  const __m256 m8 = _mm256_set1_ps(mean_dz), mh8 = _mm256_set1_ps(mean_dz_h);
  const __m256 r8 = _mm256_set1_ps(inv_std);
  for (j = 0; j + 8 <= w; j += 8) {
    const __m256 centered = _mm256_sub_ps(_mm256_sub_ps(_mm256_loadu_ps(dz + j), m8),
                                          _mm256_mul_ps(_mm256_loadu_ps(h + j), mh8));
    _mm256_storeu_ps(dz + j, _mm256_mul_ps(r8, centered));
  }
  for (; j < w; ++j) dz[j] = inv_std * (dz[j] - mean_dz - h[j] * mean_dz_h);
}

void ForwardMember(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                   const RowRange& rows, float* out, const WorkspaceRefs& ws) {
  const int n = rows.size();
  const int64_t r0 = rows.begin;
  TaskScratch& scratch = ScratchFor(s, n, ws.max_width);
  const bool cache = ws.normalized != nullptr;
  const float* input = MemberInput(s, x, k) + r0 * s.in_dim;
  for (int l = 0; l < s.num_layers; ++l) {
    const int in = s.LayerInDim(l), out_dim = s.LayerOutDim(l);
    ConstMatrixMap w(params + s.WeightOffset(l, k), out_dim, in);
    const float* bias = params + s.BiasOffset(l, k);
    ConstMatrixMap a(input, n, in);
    if (l == s.num_layers - 1) {
      float* out_rows = out + (int64_t{k} * x.batch_size + r0) * out_dim;
      MatrixMap z(out_rows, n, out_dim);
      z.noalias() = a * w.transpose();
      for (int r = 0; r < n; ++r) AddBias(bias, out_dim, out_rows + int64_t{r} * out_dim);
      return;
    }
    float* z_data = cache ? Normalized(s, ws, l, k) + r0 * out_dim : scratch.hidden.data();
    float* inv_std = cache ? InvStd(s, ws, l, k) + r0 : scratch.inv_std.data();
    MatrixMap z(z_data, n, out_dim);
    z.noalias() = a * w.transpose();
    // The next Linear reads this layer's activations from the scratch, which the epilogue may
    // overwrite now: the GEMM above has consumed the previous layer's.
    const int next_in = s.LayerInDim(l + 1);
    float* act = scratch.activated.data();
    for (int r = 0; r < n; ++r) {
      HiddenEpilogueRow(s, bias, z_data + int64_t{r} * out_dim, inv_std + r,
                        act + int64_t{r} * next_in);
    }
    input = act;
  }
}

void RebuildActivations(const EnsembleMlpShape& s, const WorkspaceRefs& ws, int k,
                        int hidden_layer, const RowRange& rows, float* a_rows) {
  const float* h = Normalized(s, ws, hidden_layer, k) + int64_t{rows.begin} * s.hidden_dim;
  const int width = s.LayerInDim(hidden_layer + 1);
  for (int r = 0; r < rows.size(); ++r) {
    ActivationRow(s, h + int64_t{r} * s.hidden_dim, a_rows + int64_t{r} * width);
  }
}

void ParamGradColumns(const EnsembleMlpShape& s, int k, int l, int rows, const float* dz,
                      const float* a, int col_begin, int col_end, float* d_params) {
  const int in = s.LayerInDim(l), out_dim = s.LayerOutDim(l), cols = col_end - col_begin;
  ConstMatrixMap dz_map(dz, rows, out_dim);
  ConstMatrixMap a_map(a, rows, in);
  MatrixMap dw(d_params + s.WeightOffset(l, k) + int64_t{col_begin} * in, cols, in);
  dw.noalias() = dz_map.middleCols(col_begin, cols).transpose() * a_map;
  // Bias gradient: column sums, rows in order.
  float* db = d_params + s.BiasOffset(l, k) + col_begin;
  for (int j = 0; j < cols; ++j) db[j] = 0.0f;
  for (int r = 0; r < rows; ++r) {
    const float* row = dz + int64_t{r} * out_dim + col_begin;
    for (int j = 0; j < cols; ++j) db[j] += row[j];
  }
}

void BackwardRows(const EnsembleMlpShape& s, const float* params, int k, int l,
                  const RowRange& rows, const float* dz, InputGradRange range, float* d_prev,
                  const WorkspaceRefs& ws) {
  const int n = rows.size();
  const int in = s.LayerInDim(l), out_dim = s.LayerOutDim(l);
  ConstMatrixMap dz_map(dz, n, out_dim);
  ConstMatrixMap w(params + s.WeightOffset(l, k), out_dim, in);
  if (l == 0) {
    MatrixMap dx(d_prev, n, range.size());
    dx.noalias() = dz_map * w.middleCols(range.begin, range.size());
    return;
  }
  float* grad_a = ScratchFor(s, n, ws.max_width).grad_a.data();
  MatrixMap da(grad_a, n, in);
  da.noalias() = dz_map * w;
  const float* h = Normalized(s, ws, l - 1, k) + int64_t{rows.begin} * s.hidden_dim;
  const float* inv_std = InvStd(s, ws, l - 1, k) + rows.begin;
  for (int r = 0; r < n; ++r) {
    HiddenBackwardRow(s, h + int64_t{r} * s.hidden_dim, inv_std[r], grad_a + int64_t{r} * in,
                      d_prev + int64_t{r} * s.hidden_dim);
  }
}

void BackwardMember(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                    const RowRange& rows, const float* d_out, float* d_params, InputGradRange range,
                    float* d_input_rows, const WorkspaceRefs& ws) {
  const int n = rows.size();
  TaskScratch& scratch = ScratchFor(s, n, ws.max_width);
  const float* dz = d_out + (int64_t{k} * x.batch_size + rows.begin) * s.out_dim;
  for (int l = s.num_layers - 1; l >= 0; --l) {
    if (d_params != nullptr) {
      // Layer l > 0 reads the activations of hidden layer l - 1, rebuilt into the scratch.
      const float* input = MemberInput(s, x, k) + int64_t{rows.begin} * s.in_dim;
      if (l > 0) {
        RebuildActivations(s, ws, k, l - 1, rows, scratch.activated.data());
        input = scratch.activated.data();
      }
      ParamGradColumns(s, k, l, n, dz, input, 0, s.LayerOutDim(l), d_params);
    }
    if (l == 0) {
      if (range.size() > 0) BackwardRows(s, params, k, 0, rows, dz, range, d_input_rows, ws);
      return;
    }
    BackwardRows(s, params, k, l, rows, dz, range, scratch.grad_z.data(), ws);
    dz = scratch.grad_z.data();
  }
}

const MemberKernels kMemberKernels = {&ForwardMember, &BackwardMember, &RebuildActivations,
                                      &ParamGradColumns, &BackwardRows};

}  // namespace pbac::kernels::internal::avx2
