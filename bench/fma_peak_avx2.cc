// The avx2 FMA loop of bench/fma_peak.h (compiled with pbac_avx2_sources).
#include <immintrin.h>

#include "bench/fma_loops.h"

namespace pbac::bench::internal {

double FmaLoopAvx2(long iterations) {
  constexpr int kAccumulators = 12;  // + 2 constants: within the 16 YMM registers, no spills
  __m256 acc[kAccumulators];
  for (int j = 0; j < kAccumulators; ++j) acc[j] = _mm256_set1_ps(1.0f + 0.01f * static_cast<float>(j));
  const __m256 a = _mm256_set1_ps(0.999999f), b = _mm256_set1_ps(1e-7f);
  for (long i = 0; i < iterations; ++i) {
    for (int j = 0; j < kAccumulators; ++j) acc[j] = _mm256_fmadd_ps(acc[j], a, b);
  }
  __m256 sum = acc[0];
  for (int j = 1; j < kAccumulators; ++j) sum = _mm256_add_ps(sum, acc[j]);
  // Keeps the loop: its result is observable.
  alignas(64) float lanes[8];
  _mm256_store_ps(lanes, sum);
  volatile float sink = lanes[0];
  (void)sink;
  return 2.0 * 8 * kAccumulators * static_cast<double>(iterations);
}

}  // namespace pbac::bench::internal
