// AVX2+FMA element passes behind kernels/optimizers.h. Only reached through the dispatch in
// kernels/optimizers.cc (core::ActiveIsa() == core::Isa::kAvx2Fma); declared only when the
// build compiles them (PBAC_HAVE_AVX2).
#pragma once

#include <cstdint>

#include "kernels/optimizers.h"

#ifdef PBAC_HAVE_AVX2
namespace pbac::kernels::internal {

void AdamUpdateAvx2(const AdamCoefficients& c, float* params, const float* grads, float* m,
                    float* v, int64_t n);
void PolyakUpdateAvx2(float tau, float one_minus_tau, const float* online, float* target,
                      int64_t n);

}  // namespace pbac::kernels::internal
#endif
