// The Simd vocabulary of kernels/x86/simd_*.h for any CPU: 8 floats in a plain array, every
// operation a loop under `#pragma omp simd` (-fopenmp-simd: OpenMP's vectorization hints only,
// no runtime), which the compiler turns into the baseline ISA's vectors (SSE2 on x86-64, NEON
// on arm64). The kScalar path: the fast kernels' bodies compiled once more, for CPUs without
// AVX2 and for other architectures. Fmadd is a·b + c with two roundings (no FMA is assumed).
#pragma once

#include <cstdint>

namespace pbac::kernels::internal::generic {

struct Simd {
  static constexpr int kLanes = 8;
  struct V {
    float x[kLanes];
  };

  static V Zero() { return Set1(0.0f); }
  static V Set1(float a) {
    V r;
#pragma omp simd
    for (int i = 0; i < kLanes; ++i) r.x[i] = a;
    return r;
  }
  static V Load(const float* p) {
    V r;
#pragma omp simd
    for (int i = 0; i < kLanes; ++i) r.x[i] = p[i];
    return r;
  }
  static void Store(float* p, V v) {
#pragma omp simd
    for (int i = 0; i < kLanes; ++i) p[i] = v.x[i];
  }
  static V LoadPartial(const float* p, int n) {
    V r = Zero();
    for (int i = 0; i < n; ++i) r.x[i] = p[i];
    return r;
  }
  static void StorePartial(float* p, V v, int n) {
    for (int i = 0; i < n; ++i) p[i] = v.x[i];
  }

#define PBAC_GENERIC_BINARY(name, expr)       \
  static V name(V a, V b) {                   \
    V r;                                      \
    _Pragma("omp simd") for (int i = 0; i < kLanes; ++i) r.x[i] = (expr); \
    return r;                                 \
  }
  PBAC_GENERIC_BINARY(Add, a.x[i] + b.x[i])
  PBAC_GENERIC_BINARY(Sub, a.x[i] - b.x[i])
  PBAC_GENERIC_BINARY(Mul, a.x[i] * b.x[i])
  PBAC_GENERIC_BINARY(Div, a.x[i] / b.x[i])
  PBAC_GENERIC_BINARY(Max, a.x[i] > b.x[i] ? a.x[i] : b.x[i])
  // x where h > 0 (h < 0), else 0; here a = h, b = x.
  PBAC_GENERIC_BINARY(WhereGt0, a.x[i] > 0.0f ? b.x[i] : 0.0f)
  PBAC_GENERIC_BINARY(WhereLt0, a.x[i] < 0.0f ? b.x[i] : 0.0f)
#undef PBAC_GENERIC_BINARY
  static V Sqrt(V a) {
    V r;
    for (int i = 0; i < kLanes; ++i) r.x[i] = __builtin_sqrtf(a.x[i]);
    return r;
  }
  static V Fmadd(V a, V b, V c) {
    V r;
#pragma omp simd
    for (int i = 0; i < kLanes; ++i) r.x[i] = a.x[i] * b.x[i] + c.x[i];
    return r;
  }
  static void StoreLanes(float* lanes, V v) { Store(lanes, v); }
  // The same fixed tree as the x86 variants: halves, then quarters, then pairs.
  static float ReduceAdd(V v) {
    for (int half = kLanes / 2; half >= 1; half /= 2) {
      for (int i = 0; i < half; ++i) v.x[i] += v.x[i + half];
    }
    return v.x[0];
  }
  static float ScalarSqrt(float a) { return __builtin_sqrtf(a); }
};

}  // namespace pbac::kernels::internal::generic
