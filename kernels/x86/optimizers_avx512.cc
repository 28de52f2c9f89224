// Adam and Polyak for AVX-512 (16-wide): kernels/simd/optimizers_simd.inc over simd_avx512.h.
// Compiled with pbac_avx512_sources; reached only through kernels/optimizers.cc's dispatch.
#include <immintrin.h>

#include <cstdint>

#include "kernels/internal/optimizers_impl.h"
#include "kernels/x86/simd_avx512.h"

namespace pbac::kernels::internal::avx512 {
#include "kernels/simd/simd_blocks.inc"
#include "kernels/simd/optimizers_simd.inc"
}  // namespace pbac::kernels::internal::avx512
