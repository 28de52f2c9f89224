// The per-member forward/backward of the fast ensemble MLP (kernels/internal/ensemble_mlp_impl.h),
// written once over the Simd vocabulary of kernels/x86/simd_*.h and compiled once per ISA:
// ensemble_mlp_avx2.cc and ensemble_mlp_avx512.cc include this file inside their own namespace,
// after <immintrin.h>, their Simd header and kernels/internal/ensemble_mlp_impl.h. Nothing else
// may be included here: every symbol it defines must stay in that ISA's namespace.
//
// The matrix products go through kernels::Gemm; bias, LayerNorm and activation are applied row
// by row right after each product, while the rows are still in cache. Precondition (checked by
// EnsembleMlp): shapes valid, B <= max_batch.
//
// Results are byte-identical for any buffer alignment and thread count: every element-wise loop
// processes the same elements in the same vector lanes whatever the addresses (unaligned loads,
// a masked last block), and every reduction adds its lanes in a fixed order that depends only on
// the row length. They differ between ISAs (other lane counts and GEMM kernels).

using V = Simd::V;
constexpr int kLanes = Simd::kLanes;
constexpr float kLayerNormEps = 1e-5f;

inline float* Normalized(const EnsembleMlpShape& s, const WorkspaceRefs& ws, int l, int k) {
  return ws.normalized + (int64_t{l} * s.num_members + k) * ws.max_batch * s.hidden_dim;
}
inline float* InvStd(const EnsembleMlpShape& s, const WorkspaceRefs& ws, int l, int k) {
  return ws.inv_std + (int64_t{l} * s.num_members + k) * ws.max_batch;
}
// c[n x out] = rows · Wᵀ for W [out x in] (leading dimension in): one product per part of the
// rows, the second added to the first.
inline void LinearProduct(int n, int out, int in, const LayerInputRows& rows, const float* w,
                          float* c, int ldc) {
  Gemm(Op::kNone, Op::kTranspose, n, out, rows.split, rows.a, rows.lda, w, in, c, ldc);
  if (rows.split < in) {
    GemmAccumulate(Op::kNone, Op::kTranspose, n, out, in - rows.split, rows.b, rows.ldb,
                   w + rows.split, in, c, ldc);
  }
}

// Four vector accumulators, summed as ((a0 + a1) + (a2 + a3)) and then across lanes as a fixed
// tree (Simd::ReduceAdd).
struct Lanes4 {
  V a0 = Simd::Zero(), a1 = Simd::Zero(), a2 = Simd::Zero(), a3 = Simd::Zero();
  float Total() const { return Simd::ReduceAdd(Simd::Add(Simd::Add(a0, a1), Simd::Add(a2, a3))); }
};

// Adds term(j, count) for every block of n floats into acc: blocks of 4·kLanes spread over the
// four accumulators, then single blocks into a0; the last, short block's lanes beyond n are
// zeroed before they are added (term sees zeros loaded there, e.g. (0 - mean)² would count).
template <typename Term>
inline void SumBlocks(int n, Lanes4& acc, Term&& term) {
  int j = 0;
  for (; j + 4 * kLanes <= n; j += 4 * kLanes) {
    acc.a0 = Simd::Add(acc.a0, term(j, kLanes));
    acc.a1 = Simd::Add(acc.a1, term(j + kLanes, kLanes));
    acc.a2 = Simd::Add(acc.a2, term(j + 2 * kLanes, kLanes));
    acc.a3 = Simd::Add(acc.a3, term(j + 3 * kLanes, kLanes));
  }
  for (; j + kLanes <= n; j += kLanes) acc.a0 = Simd::Add(acc.a0, term(j, kLanes));
  if (j < n) {
    float kept[kLanes];
    Simd::StoreLanes(kept, term(j, n - j));
    acc.a0 = Simd::Add(acc.a0, Simd::LoadPartial(kept, n - j));
  }
}

// a = activation(h) for one row of width w, h = h_of(z + j, count) per block (which may also
// rewrite z in place). CReLU writes [relu(h), relu(-h)] (2w values).
template <typename T, typename HOf>
inline void ActivateRow(const EnsembleMlpShape& s, int w, T* z, float* a, HOf&& h_of) {
  const V zero = Simd::Zero();
  const bool crelu = s.activation == Activation::kCrelu;
  for (int j = 0; j < w; j += kLanes) {
    const int count = BlockCount(w, j);
    const V h = h_of(z + j, count);
    StoreN(a + j, Simd::Max(h, zero), count);
    if (crelu) StoreN(a + w + j, Simd::Max(Simd::Sub(zero, h), zero), count);
  }
}

// Bias, LayerNorm and activation over one row of z (in place), writing the next layer's input.
inline void HiddenEpilogueRow(const EnsembleMlpShape& s, const float* bias, float* z,
                              float* inv_std, float* a) {
  const int w = s.hidden_dim;
  if (!s.layer_norm) {
    *inv_std = 1.0f;
    ActivateRow(s, w, z, a, [&](float* src, int count) {
      const V h = Simd::Add(LoadN(src, count), LoadN(bias + (src - z), count));
      StoreN(src, h, count);
      return h;
    });
    return;
  }
  Lanes4 sum;
  SumBlocks(w, sum, [&](int i, int count) {
    const V v = Simd::Add(LoadN(z + i, count), LoadN(bias + i, count));
    StoreN(z + i, v, count);
    return v;
  });
  const float mean = sum.Total() / static_cast<float>(w);
  const V mean_v = Simd::Set1(mean);
  Lanes4 squares;
  SumBlocks(w, squares, [&](int i, int count) {
    const V c = Simd::Sub(LoadN(z + i, count), mean_v);
    return Simd::Mul(c, c);
  });
  const float r =
      1.0f / Simd::ScalarSqrt(squares.Total() / static_cast<float>(w) + kLayerNormEps);
  *inv_std = r;
  // Normalize and activate in one pass (z keeps the normalized row: the backward reads it).
  const V r_v = Simd::Set1(r);
  ActivateRow(s, w, z, a, [&](float* src, int count) {
    const V h = Simd::Mul(Simd::Sub(LoadN(src, count), mean_v), r_v);
    StoreN(src, h, count);
    return h;
  });
}

// The activation of one cached hidden row (the next Linear's input), as the forward wrote it.
inline void ActivationRow(const EnsembleMlpShape& s, const float* h, float* a) {
  ActivateRow(s, s.hidden_dim, h, a, [](const float* src, int count) { return LoadN(src, count); });
}

// Activation and LayerNorm backward over one row: dz from da (the next Linear's input grad).
inline void HiddenBackwardRow(const EnsembleMlpShape& s, const float* h, float inv_std,
                              const float* da, float* dz) {
  const int w = s.hidden_dim;
  const bool crelu = s.activation == Activation::kCrelu;
  for (int j = 0; j < w; j += kLanes) {
    const int count = BlockCount(w, j);
    const V hv = LoadN(h + j, count);
    V g = Simd::WhereGt0(hv, LoadN(da + j, count));
    if (crelu) g = Simd::Sub(g, Simd::WhereLt0(hv, LoadN(da + w + j, count)));
    StoreN(dz + j, g, count);
  }
  if (!s.layer_norm) return;
  Lanes4 sum_dz, sum_dz_h;
  SumBlocks(w, sum_dz, [&](int i, int count) { return LoadN(dz + i, count); });
  SumBlocks(w, sum_dz_h,
            [&](int i, int count) { return Simd::Mul(LoadN(dz + i, count), LoadN(h + i, count)); });
  const V mean_dz = Simd::Set1(sum_dz.Total() / static_cast<float>(w));
  const V mean_dz_h = Simd::Set1(sum_dz_h.Total() / static_cast<float>(w));
  const V r = Simd::Set1(inv_std);
  for (int j = 0; j < w; j += kLanes) {
    const int count = BlockCount(w, j);
    const V centered = Simd::Sub(Simd::Sub(LoadN(dz + j, count), mean_dz),
                                 Simd::Mul(LoadN(h + j, count), mean_dz_h));
    StoreN(dz + j, Simd::Mul(r, centered), count);
  }
}

// All layers for one block of rows (at most kForwardRowBlock).
void ForwardBlock(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                  const RowRange& rows, float* out, const WorkspaceRefs& ws) {
  const int n = rows.size();
  const int64_t r0 = rows.begin;
  const TaskScratch scratch = ScratchFor(s, n, ws.max_width);
  const bool cache = ws.normalized != nullptr;
  LayerInputRows input = MemberInputRows(s, x, k, r0);
  for (int l = 0; l < s.num_layers; ++l) {
    const int in = s.LayerInDim(l), out_dim = s.LayerOutDim(l);
    const float* w = params + s.WeightOffset(l, k);
    const float* bias = params + s.BiasOffset(l, k);
    if (l == s.num_layers - 1) {
      float* out_rows = out + (int64_t{k} * x.batch_size + r0) * out_dim;
      LinearProduct(n, out_dim, in, input, w, out_rows, out_dim);
      for (int r = 0; r < n; ++r) {
        float* row = out_rows + int64_t{r} * out_dim;
        for (int j = 0; j < out_dim; ++j) row[j] += bias[j];
      }
      return;
    }
    float* z = cache ? Normalized(s, ws, l, k) + r0 * out_dim : scratch.hidden;
    float* inv_std = cache ? InvStd(s, ws, l, k) + r0 : scratch.inv_std;
    LinearProduct(n, out_dim, in, input, w, z, out_dim);
    // The next Linear reads this layer's activations from the scratch, which the epilogue may
    // overwrite now: the GEMM above has consumed the previous layer's.
    const int next_in = s.LayerInDim(l + 1);
    float* act = scratch.activated;
    for (int r = 0; r < n; ++r) {
      HiddenEpilogueRow(s, bias, z + int64_t{r} * out_dim, inv_std + r,
                        act + int64_t{r} * next_in);
    }
    input = WholeRows(act, next_in);
  }
}

// Rows per pass through all layers: a block's activations ([rows x m·W] floats, 512 KB at
// m·W = 512) stay in the core's L2 cache from one layer's epilogue to the next layer's GEMM,
// whatever the batch size. A constant, so the blocking depends on the shape only.
constexpr int kForwardRowBlock = 256;

void ForwardMember(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                   const RowRange& rows, float* out, const WorkspaceRefs& ws) {
  for (int begin = rows.begin; begin < rows.end; begin += kForwardRowBlock) {
    const int end = rows.end - begin < kForwardRowBlock ? rows.end : begin + kForwardRowBlock;
    ForwardBlock(s, params, x, k, {begin, end}, out, ws);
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
                      const LayerInputRows& a, int col_begin, int col_end, float* d_params) {
  const int in = s.LayerInDim(l), out_dim = s.LayerOutDim(l), cols = col_end - col_begin;
  // dW[cols x in] = dz[:, cols]ᵀ · a, by the parts of a.
  float* dw = d_params + s.WeightOffset(l, k) + int64_t{col_begin} * in;
  Gemm(Op::kTranspose, Op::kNone, cols, a.split, rows, dz + col_begin, out_dim, a.a, a.lda, dw,
       in);
  if (a.split < in) {
    Gemm(Op::kTranspose, Op::kNone, cols, in - a.split, rows, dz + col_begin, out_dim, a.b,
         a.ldb, dw + a.split, in);
  }
  // Bias gradient: column sums, rows in order.
  float* db = d_params + s.BiasOffset(l, k) + col_begin;
  for (int j = 0; j < cols; j += kLanes) {
    const int count = BlockCount(cols, j);
    V sum = Simd::Zero();
    for (int r = 0; r < rows; ++r) {
      sum = Simd::Add(sum, LoadN(dz + int64_t{r} * out_dim + col_begin + j, count));
    }
    StoreN(db + j, sum, count);
  }
}

void BackwardRows(const EnsembleMlpShape& s, const float* params, int k, int l,
                  const RowRange& rows, const float* dz, InputGradRange range, float* d_prev,
                  const WorkspaceRefs& ws) {
  const int n = rows.size();
  const int in = s.LayerInDim(l), out_dim = s.LayerOutDim(l);
  const float* w = params + s.WeightOffset(l, k);
  if (l == 0) {
    // dX[n x cols] = dz · W[:, range].
    Gemm(Op::kNone, Op::kNone, n, range.size(), out_dim, dz, out_dim, w + range.begin, in,
         d_prev, range.size());
    return;
  }
  float* grad_a = ScratchFor(s, n, ws.max_width).grad_a;
  Gemm(Op::kNone, Op::kNone, n, in, out_dim, dz, out_dim, w, in, grad_a, in);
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
  const TaskScratch scratch = ScratchFor(s, n, ws.max_width);
  const float* dz = d_out + (int64_t{k} * x.batch_size + rows.begin) * s.out_dim;
  for (int l = s.num_layers - 1; l >= 0; --l) {
    if (d_params != nullptr) {
      // Layer l > 0 reads the activations of hidden layer l - 1, rebuilt into the scratch.
      LayerInputRows input = MemberInputRows(s, x, k, rows.begin);
      if (l > 0) {
        RebuildActivations(s, ws, k, l - 1, rows, scratch.activated);
        input = WholeRows(scratch.activated, s.LayerInDim(l));
      }
      ParamGradColumns(s, k, l, n, dz, input, 0, s.LayerOutDim(l), d_params);
    }
    if (l == 0) {
      if (range.size() > 0) BackwardRows(s, params, k, 0, rows, dz, range, d_input_rows, ws);
      return;
    }
    BackwardRows(s, params, k, l, rows, dz, range, scratch.grad_z, ws);
    dz = scratch.grad_z;
  }
}

const MemberKernels kMemberKernels = {&ForwardMember, &BackwardMember, &RebuildActivations,
                                      &ParamGradColumns, &BackwardRows};
