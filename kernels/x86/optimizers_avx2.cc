// Adam and Polyak for AVX2+FMA (8-wide): kernels/simd/optimizers_simd.inc over simd_avx2.h.
// Compiled with pbac_avx2_sources; reached only through kernels/optimizers.cc's dispatch.
#include <immintrin.h>

#include <cstdint>

#include "kernels/internal/optimizers_impl.h"
#include "kernels/x86/simd_avx2.h"

namespace pbac::kernels::internal::avx2 {
#include "kernels/simd/simd_blocks.inc"
#include "kernels/simd/optimizers_simd.inc"
}  // namespace pbac::kernels::internal::avx2
