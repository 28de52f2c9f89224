// 16-wide float vectors with AVX-512 F/BW/DQ/VL intrinsics: the same vocabulary as simd_avx2.h
// (see there), for translation units compiled with pbac_avx512_sources, in namespace
// internal::avx512.
#pragma once

#include <immintrin.h>

#include <cstdint>

namespace pbac::kernels::internal::avx512 {

struct Simd {
  using V = __m512;
  static constexpr int kLanes = 16;

  static V Zero() { return _mm512_setzero_ps(); }
  static V Set1(float x) { return _mm512_set1_ps(x); }
  static V Load(const float* p) { return _mm512_loadu_ps(p); }
  static void Store(float* p, V v) { _mm512_storeu_ps(p, v); }
  static __mmask16 PartialMask(int n) { return static_cast<__mmask16>((1u << n) - 1u); }
  static V LoadPartial(const float* p, int n) { return _mm512_maskz_loadu_ps(PartialMask(n), p); }
  static void StorePartial(float* p, V v, int n) { _mm512_mask_storeu_ps(p, PartialMask(n), v); }

  static V Add(V a, V b) { return _mm512_add_ps(a, b); }
  static V Sub(V a, V b) { return _mm512_sub_ps(a, b); }
  static V Mul(V a, V b) { return _mm512_mul_ps(a, b); }
  static V Div(V a, V b) { return _mm512_div_ps(a, b); }
  static V Sqrt(V a) { return _mm512_sqrt_ps(a); }
  static V Fmadd(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
  static V Max(V a, V b) { return _mm512_max_ps(a, b); }
  static V WhereGt0(V h, V x) {
    return _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(h, _mm512_setzero_ps(), _CMP_GT_OQ), x);
  }
  static V WhereLt0(V h, V x) {
    return _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(h, _mm512_setzero_ps(), _CMP_LT_OQ), x);
  }
  static void StoreLanes(float* lanes, V v) { _mm512_storeu_ps(lanes, v); }
  // The sum of the lanes as a fixed tree: halves, then quarters, eighths and pairs.
  static float ReduceAdd(V v) {
    const __m256 h = _mm256_add_ps(_mm512_castps512_ps256(v), _mm512_extractf32x8_ps(v, 1));
    __m128 x = _mm_add_ps(_mm256_castps256_ps128(h), _mm256_extractf128_ps(h, 1));
    x = _mm_add_ps(x, _mm_movehl_ps(x, x));
    x = _mm_add_ss(x, _mm_movehdup_ps(x));
    return _mm_cvtss_f32(x);
  }
  static float ScalarSqrt(float x) { return _mm_cvtss_f32(_mm_sqrt_ss(_mm_set_ss(x))); }
};

}  // namespace pbac::kernels::internal::avx512
