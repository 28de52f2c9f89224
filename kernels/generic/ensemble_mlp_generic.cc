// The fast ensemble MLP's member kernels for any CPU (core::Isa::kScalar):
// kernels/simd/ensemble_mlp_member.inc over simd_generic.h, compiled with the baseline flags and
// -fopenmp-simd.
#include <cstdint>

#include "kernels/gemm.h"
#include "kernels/generic/simd_generic.h"
#include "kernels/internal/ensemble_mlp_impl.h"

namespace pbac::kernels::internal::generic {
#include "kernels/simd/simd_blocks.inc"
#include "kernels/simd/ensemble_mlp_member.inc"
}  // namespace pbac::kernels::internal::generic
