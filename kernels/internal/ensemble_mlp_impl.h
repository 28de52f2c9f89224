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

struct MemberKernels {
  // Forward of member k for all rows of x, filling member k's slices of the workspace.
  void (*forward)(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                  float* out, const WorkspaceRefs& ws);
  // Backward of member k: gradients into d_params (its own blocks, overwritten), input
  // gradients into d_input_k ([B x ncols], overwritten) when the range is non-empty.
  void (*backward)(const EnsembleMlpShape& s, const float* params, const EnsembleInput& x, int k,
                   const float* d_out, float* d_params, InputGradRange range, float* d_input_k,
                   const WorkspaceRefs& ws);
};

#ifdef PBAC_HAVE_AVX2
namespace avx2 {
extern const MemberKernels kMemberKernels;
}
#endif

}  // namespace pbac::kernels::internal
