// Private to kernels/: the per-member forward/backward of the fast ensemble MLP
// (simd/ensemble_mlp_member.inc, compiled per ISA). EnsembleMlp uses the variant of
// core::ActiveIsa(): AVX-512, AVX2, or the generic one on kScalar.
#pragma once

#include "kernels/ensemble_mlp.h"

namespace pbac::kernels::internal {

// Raw views of an EnsembleWorkspace. Hidden layer l of member k owns
// normalized + (l*K + k)*max_batch*W and inv_std + (l*K + k)*max_batch; null for a forward
// without a cache (the kernels then keep those rows in their per-thread scratch).
struct WorkspaceRefs {
  float* normalized;
  float* inv_std;
  int max_batch;
  int max_width;  // max over layers of in_l and out_l: the per-thread scratch's row width
};

// What one member task needs only while it runs: the activation matrix (the next Linear's
// input), the backward's two gradient buffers ([rows x max_width] each), and, for a forward
// without a cache, the hidden rows ([rows x W]) and their 1/std. It is per thread, not in the
// workspace, so that it stays in the core's L2 cache from one member to the next: keeping every
// member's activations in the workspace (K·B·m·W floats per layer, 10 MB at K = 10, B = 256)
// made each epilogue store a cache miss. The backward rebuilds the activations from the cached
// hidden rows, which is exact. Defined in ensemble_mlp.cc (outside the ISA translation units,
// which must not instantiate library templates); grows to the largest task seen on the calling
// thread, never shrinks; valid until that thread's next call.
struct TaskScratch {
  float* hidden;
  float* inv_std;
  float* activated;
  float* grad_a;
  float* grad_z;
};
TaskScratch ScratchFor(const EnsembleMlpShape& s, int rows, int max_width);

// A Linear layer's input rows as the GEMMs read them: columns [0, split) at `a` (leading
// dimension lda), columns [split, in) at `b` (ldb). One matrix (split = in, b unused) except for
// a state-action input's first layer: states at a, the member's actions at b.
struct LayerInputRows {
  const float* a;
  int lda;
  const float* b;
  int ldb;
  int split;
};
inline LayerInputRows WholeRows(const float* a, int in) { return {a, in, nullptr, 0, in}; }
// The first layer's input of member k from batch row r0 on.
inline LayerInputRows MemberInputRows(const EnsembleMlpShape& s, const EnsembleInput& x, int k,
                                      int64_t r0) {
  switch (x.mode) {
    case InputMode::kShared: return WholeRows(x.data + r0 * s.in_dim, s.in_dim);
    case InputMode::kPerMember:
      return WholeRows(x.data + (int64_t{k} * x.batch_size + r0) * s.in_dim, s.in_dim);
    case InputMode::kStateAction: break;
  }
  return {x.data + r0 * x.state_dim, x.state_dim, x.actions + x.action_rows.Offset(k, r0),
          static_cast<int>(x.action_rows.row_stride), x.state_dim};
}

// Rows [begin, end) of the batch.
struct RowRange {
  int begin;
  int end;
  int size() const { return end - begin; }
};

struct MemberKernels {
  // Forward of member k for `rows` of x, filling those rows of member k's workspace slices
  // (when it has them).
  void (*forward)(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                  const RowRange& rows, float* out, const WorkspaceRefs& ws);
  // Backward of member k over `rows`: the gradient those rows contribute, written into member k's
  // blocks of `d_params` (overwritten; a full parameter-layout array; null: no parameter
  // gradient), and the input gradients of those rows into d_input_rows ([rows x ncols],
  // overwritten) when the range is non-empty.
  void (*backward)(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                   const RowRange& rows, const float* d_out, float* d_params,
                   InputGradRange range, float* d_input_rows, const WorkspaceRefs& ws);

  // The pieces of `backward`, for a single network whose parameter gradient is split over output
  // columns instead of row tiles (EnsembleMlp::Backward):
  // a_rows ([rows x m·W]) = the activations of hidden layer `hidden_layer` for `rows`, rebuilt
  // from the cached normalized rows.
  void (*rebuild_activations)(const EnsembleMlpShape& s, const WorkspaceRefs& ws, int k,
                              int hidden_layer, const RowRange& rows, float* a_rows);
  // Output columns [col_begin, col_end) of layer l's parameter gradient over `rows` rows: weight
  // rows and bias entries col_begin.. of member k in d_params (overwritten), from dz
  // ([rows x out_l]) and the layer's input rows a. Each entry is one GEMM over all rows, so the
  // split over columns does not change it.
  void (*param_grad_columns)(const EnsembleMlpShape& s, int k, int l, int rows, const float* dz,
                             const LayerInputRows& a, int col_begin, int col_end,
                             float* d_params);
  // From layer l's output gradient dz ([rows x out_l], the given rows only): for l > 0 the
  // gradient of hidden layer l-1's pre-activation into d_prev ([rows x W]); for l = 0 the input
  // gradient of `range`'s columns into d_prev ([rows x range.size()]).
  void (*backward_rows)(const EnsembleMlpShape& s, const float* params, int k, int l,
                        const RowRange& rows, const float* dz, InputGradRange range,
                        float* d_prev, const WorkspaceRefs& ws);
};

// Row tiles per member, from the shape and batch size only (never the thread count, which must
// not change any result). Ensembles split over members; a single network (the multi-head actor)
// splits into up to 4 tiles of at least kMinTileRows rows, and its parameter gradient into as
// many column chunks. Tiling cost ~20 % for K = 2 on 2 cores (smaller GEMMs, and then a sum of
// per-tile gradients), which is why small ensembles are not tiled.
constexpr int kMinTileRows = 64;
constexpr int kMaxTilesSingleNetwork = 4;
inline int RowTilesPerMember(const EnsembleMlpShape& s, int batch_size) {
  if (s.num_members > 1) return 1;
  const int possible = batch_size / kMinTileRows;
  return possible < 1 ? 1 : (possible < kMaxTilesSingleNetwork ? possible : kMaxTilesSingleNetwork);
}
inline RowRange RowTile(int batch_size, int tiles, int t) {
  const int rows = (batch_size + tiles - 1) / tiles;
  const int begin = t * rows;
  return {begin, begin + rows < batch_size ? begin + rows : batch_size};
}

namespace generic {
extern const MemberKernels kMemberKernels;
}
#ifdef PBAC_HAVE_AVX2
namespace avx2 {
extern const MemberKernels kMemberKernels;
}
#endif
#ifdef PBAC_HAVE_AVX512
namespace avx512 {
extern const MemberKernels kMemberKernels;
}
#endif

}  // namespace pbac::kernels::internal
