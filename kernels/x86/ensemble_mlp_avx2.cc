// The fast ensemble MLP's member kernels for AVX2+FMA (8-wide): kernels/simd/ensemble_mlp_member.inc
// over simd_avx2.h. Compiled with -mavx2 -mfma, reached only when core::ActiveIsa() is kAvx2Fma.
#include <immintrin.h>

#include <cstdint>

#include "kernels/gemm.h"
#include "kernels/internal/ensemble_mlp_impl.h"
#include "kernels/x86/simd_avx2.h"

namespace pbac::kernels::internal::avx2 {
#include "kernels/simd/simd_blocks.inc"
#include "kernels/simd/ensemble_mlp_member.inc"
}  // namespace pbac::kernels::internal::avx2
