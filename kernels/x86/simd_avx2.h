// 8-wide float vectors for the kernel bodies shared between ISAs (kernels/simd/*.inc): the one
// vocabulary those bodies use, defined here with AVX2+FMA intrinsics and in simd_avx512.h with
// AVX-512 ones. Include only from translation units compiled with pbac_avx2_sources; everything
// is in namespace internal::avx2, so no symbol is shared with another ISA's code.
#pragma once

#include <immintrin.h>

#include <cstdint>

namespace pbac::kernels::internal::avx2 {

struct Simd {
  using V = __m256;
  static constexpr int kLanes = 8;

  static V Zero() { return _mm256_setzero_ps(); }
  static V Set1(float x) { return _mm256_set1_ps(x); }
  static V Load(const float* p) { return _mm256_loadu_ps(p); }
  static void Store(float* p, V v) { _mm256_storeu_ps(p, v); }
  // The first n (0 <= n < kLanes) lanes; the others read as 0 and are never written.
  static __m256i PartialMask(int n) {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
  static V LoadPartial(const float* p, int n) { return _mm256_maskload_ps(p, PartialMask(n)); }
  static void StorePartial(float* p, V v, int n) { _mm256_maskstore_ps(p, PartialMask(n), v); }

  static V Add(V a, V b) { return _mm256_add_ps(a, b); }
  static V Sub(V a, V b) { return _mm256_sub_ps(a, b); }
  static V Mul(V a, V b) { return _mm256_mul_ps(a, b); }
  static V Div(V a, V b) { return _mm256_div_ps(a, b); }
  static V Sqrt(V a) { return _mm256_sqrt_ps(a); }
  static V Fmadd(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }  // a·b + c, one rounding
  static V Max(V a, V b) { return _mm256_max_ps(a, b); }
  // x where h > 0 (h < 0), else 0.
  static V WhereGt0(V h, V x) {
    return _mm256_and_ps(_mm256_cmp_ps(h, _mm256_setzero_ps(), _CMP_GT_OQ), x);
  }
  static V WhereLt0(V h, V x) {
    return _mm256_and_ps(_mm256_cmp_ps(h, _mm256_setzero_ps(), _CMP_LT_OQ), x);
  }
  static void StoreLanes(float* lanes, V v) { _mm256_storeu_ps(lanes, v); }
  // The sum of the lanes as a fixed tree: halves, then quarters, then pairs.
  static float ReduceAdd(V v) {
    __m128 x = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    x = _mm_add_ps(x, _mm_movehl_ps(x, x));
    x = _mm_add_ss(x, _mm_movehdup_ps(x));
    return _mm_cvtss_f32(x);
  }
  // sqrt(x) for one float, without <cmath>'s inline functions (emitted as weak symbols at -O0,
  // they would be compiled for this ISA and could be picked by the linker for other code).
  static float ScalarSqrt(float x) { return _mm_cvtss_f32(_mm_sqrt_ss(_mm_set_ss(x))); }
};

}  // namespace pbac::kernels::internal::avx2
