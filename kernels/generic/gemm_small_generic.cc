// kernels::Gemm's small-dimension loops for any CPU (core::Isa::kScalar):
// kernels/simd/gemm_small.inc over simd_generic.h.
#include <cstdint>

#include "kernels/generic/simd_generic.h"
#include "kernels/internal/gemm_small.h"

namespace pbac::kernels::internal::generic {
#include "kernels/simd/simd_blocks.inc"
#include "kernels/simd/gemm_small.inc"
}  // namespace pbac::kernels::internal::generic
