// kernels::Gemm's small-dimension loops for AVX-512: kernels/simd/gemm_small.inc over simd_avx512.h.
// Compiled with pbac_avx512_sources; reached only through kernels/gemm.cc's dispatch.
#include <immintrin.h>

#include <cstdint>

#include "kernels/internal/gemm_small.h"
#include "kernels/x86/simd_avx512.h"

namespace pbac::kernels::internal::avx512 {
#include "kernels/simd/simd_blocks.inc"
#include "kernels/simd/gemm_small.inc"
}  // namespace pbac::kernels::internal::avx512
