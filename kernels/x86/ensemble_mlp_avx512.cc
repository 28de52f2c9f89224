// The fast ensemble MLP's member kernels for AVX-512 (16-wide): kernels/simd/ensemble_mlp_member.inc
// over simd_avx512.h. Compiled with pbac_avx512_sources, reached only when core::ActiveIsa() is
// kAvx512.
#include <immintrin.h>

#include <cstdint>

#include "kernels/gemm.h"
#include "kernels/internal/ensemble_mlp_impl.h"
#include "kernels/x86/simd_avx512.h"

namespace pbac::kernels::internal::avx512 {
#include "kernels/simd/simd_blocks.inc"
#include "kernels/simd/ensemble_mlp_member.inc"
}  // namespace pbac::kernels::internal::avx512
