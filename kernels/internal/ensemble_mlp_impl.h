// Private to kernels/: the per-member forward/backward of the fast ensemble MLP
// (x86/ensemble_mlp_avx2.cc). EnsembleMlp uses it when core::ActiveIsa() reports AVX2+FMA and
// falls back to the scalar reference (kernels/ref) otherwise.
#pragma once

#include "kernels/ensemble_mlp.h"

namespace pbac::kernels::internal {

// Raw views of an EnsembleWorkspace. Hidden layer l of member k owns:
//   normalized + (l*K + k)*max_batch*W, activated + (l*K + k)*max_batch*m*W,
//   inv_std + (l*K + k)*max_batch; scratch grad_a/grad_z + k*max_batch*max_width;
//   grad_input + k*max_batch*ncols.
struct WorkspaceRefs {
  float* normalized;
  float* activated;
  float* inv_std;
  float* grad_a;
  float* grad_z;
  float* grad_input;
  int max_batch;
  int max_width;  // max over layers of in_l and out_l
};

// Rows [begin, end) of the batch.
struct RowRange {
  int begin;
  int end;
  int size() const { return end - begin; }
};

struct MemberKernels {
  // Forward of member k for `rows` of x, filling those rows of member k's workspace slices.
  void (*forward)(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                  const RowRange& rows, float* out, const WorkspaceRefs& ws);
  // Backward of member k over `rows`: the gradient those rows contribute, written into member k's
  // blocks of `d_params` (overwritten; a full parameter-layout array; null: no parameter
  // gradient), and the input gradients of those rows into d_input_rows ([rows x ncols],
  // overwritten) when the range is non-empty.
  void (*backward)(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                   const RowRange& rows, const float* d_out, float* d_params,
                   InputGradRange range, float* d_input_rows, const WorkspaceRefs& ws);
};

// Row tiles per member, from the shape and batch size only (never the thread count, since the
// parameter gradient is summed over tiles in tile order). Ensembles split over members; a
// single network (the multi-head actor) splits into up to 4 tiles of at least kMinTileRows
// rows. Tiling costs ~20 % for K = 2 on 2 cores (smaller GEMMs plus the tile sum), which is why
// small ensembles are not tiled.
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

#ifdef PBAC_HAVE_AVX2
namespace avx2 {
extern const MemberKernels kMemberKernels;
}
#endif

}  // namespace pbac::kernels::internal
