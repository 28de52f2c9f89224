// Private to kernels/: the vectorized element passes behind kernels/optimizers.h, one namespace
// per ISA (kernels/simd/optimizers_simd.inc compiled per ISA), declared only when the build has
// them. Reached only through kernels/optimizers.cc's dispatch.
#pragma once

#include <cstdint>

#include "kernels/optimizers.h"

namespace pbac::kernels::internal {

#ifdef PBAC_HAVE_AVX2
namespace avx2 {
void AdamUpdate(const AdamCoefficients& c, float* params, const float* grads, float* m, float* v,
                int64_t n);
void PolyakUpdate(float tau, float one_minus_tau, const float* online, float* target, int64_t n);
}  // namespace avx2
#endif
#ifdef PBAC_HAVE_AVX512
namespace avx512 {
void AdamUpdate(const AdamCoefficients& c, float* params, const float* grads, float* m, float* v,
                int64_t n);
void PolyakUpdate(float tau, float one_minus_tau, const float* online, float* target, int64_t n);
}  // namespace avx512
#endif

}  // namespace pbac::kernels::internal
