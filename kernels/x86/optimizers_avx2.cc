// Compiled with -mavx2 -mfma; reached only through kernels/optimizers.cc's dispatch.
//
// Every element, in the 8-wide body or in the tail, runs the same operations: the tail uses the
// scalar (_ss) forms of the body's intrinsics in the same order, so results do not depend on where
// an element sits. Only intrinsics (always inlined) are used here, no inline library functions
// such as std::fma or std::sqrt: at -O0 those would be emitted as weak symbols compiled for AVX2,
// which the linker could pick for the scalar translation units too.
#include "kernels/x86/optimizers_avx2.h"

#include <immintrin.h>

namespace pbac::kernels::internal {

void AdamUpdateAvx2(const AdamCoefficients& c, float* params, const float* grads, float* m,
                    float* v, int64_t n) {
  const __m256 beta1 = _mm256_set1_ps(c.beta1);
  const __m256 one_minus_beta1 = _mm256_set1_ps(c.one_minus_beta1);
  const __m256 beta2 = _mm256_set1_ps(c.beta2);
  const __m256 one_minus_beta2 = _mm256_set1_ps(c.one_minus_beta2);
  const __m256 step_size = _mm256_set1_ps(c.step_size);
  const __m256 bc2_sqrt = _mm256_set1_ps(c.bias_correction2_sqrt);
  const __m256 eps = _mm256_set1_ps(c.eps);
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 g = _mm256_loadu_ps(grads + i);
    __m256 mi = _mm256_loadu_ps(m + i);
    __m256 vi = _mm256_loadu_ps(v + i);
    mi = _mm256_fmadd_ps(one_minus_beta1, g, _mm256_mul_ps(beta1, mi));
    vi = _mm256_fmadd_ps(_mm256_mul_ps(one_minus_beta2, g), g, _mm256_mul_ps(beta2, vi));
    const __m256 denom = _mm256_add_ps(_mm256_div_ps(_mm256_sqrt_ps(vi), bc2_sqrt), eps);
    const __m256 p = _mm256_sub_ps(_mm256_loadu_ps(params + i),
                                   _mm256_div_ps(_mm256_mul_ps(step_size, mi), denom));
    _mm256_storeu_ps(m + i, mi);
    _mm256_storeu_ps(v + i, vi);
    _mm256_storeu_ps(params + i, p);
  }
  for (; i < n; ++i) {
    const __m128 g = _mm_set_ss(grads[i]);
    const __m128 mi = _mm_fmadd_ss(_mm256_castps256_ps128(one_minus_beta1), g,
                                   _mm_mul_ss(_mm256_castps256_ps128(beta1), _mm_set_ss(m[i])));
    const __m128 vi =
        _mm_fmadd_ss(_mm_mul_ss(_mm256_castps256_ps128(one_minus_beta2), g), g,
                     _mm_mul_ss(_mm256_castps256_ps128(beta2), _mm_set_ss(v[i])));
    const __m128 denom = _mm_add_ss(
        _mm_div_ss(_mm_sqrt_ss(vi), _mm256_castps256_ps128(bc2_sqrt)), _mm256_castps256_ps128(eps));
    const __m128 p =
        _mm_sub_ss(_mm_set_ss(params[i]),
                   _mm_div_ss(_mm_mul_ss(_mm256_castps256_ps128(step_size), mi), denom));
    params[i] = _mm_cvtss_f32(p);
    m[i] = _mm_cvtss_f32(mi);
    v[i] = _mm_cvtss_f32(vi);
  }
}

void PolyakUpdateAvx2(float tau, float one_minus_tau, const float* online, float* target,
                      int64_t n) {
  const __m256 t = _mm256_set1_ps(tau);
  const __m256 omt = _mm256_set1_ps(one_minus_tau);
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 x = _mm256_fmadd_ps(t, _mm256_loadu_ps(online + i),
                                     _mm256_mul_ps(omt, _mm256_loadu_ps(target + i)));
    _mm256_storeu_ps(target + i, x);
  }
  for (; i < n; ++i) {
    const __m128 x = _mm_fmadd_ss(_mm256_castps256_ps128(t), _mm_set_ss(online[i]),
                                  _mm_mul_ss(_mm256_castps256_ps128(omt), _mm_set_ss(target[i])));
    target[i] = _mm_cvtss_f32(x);
  }
}

}  // namespace pbac::kernels::internal
