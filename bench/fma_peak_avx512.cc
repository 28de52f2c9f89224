// The avx512 FMA loop of bench/fma_peak.h (compiled with pbac_avx512_sources).
#include <immintrin.h>

#include "bench/fma_loops.h"

namespace pbac::bench::internal {

double FmaLoopAvx512(long iterations) {
  constexpr int kAccumulators = 16;  // of the 32 ZMM registers
  __m512 acc[kAccumulators];
  for (int j = 0; j < kAccumulators; ++j) acc[j] = _mm512_set1_ps(1.0f + 0.01f * static_cast<float>(j));
  const __m512 a = _mm512_set1_ps(0.999999f), b = _mm512_set1_ps(1e-7f);
  for (long i = 0; i < iterations; ++i) {
    for (int j = 0; j < kAccumulators; ++j) acc[j] = _mm512_fmadd_ps(acc[j], a, b);
  }
  __m512 sum = acc[0];
  for (int j = 1; j < kAccumulators; ++j) sum = _mm512_add_ps(sum, acc[j]);
  // Keeps the loop: its result is observable.
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, sum);
  volatile float sink = lanes[0];
  (void)sink;
  return 2.0 * 16 * kAccumulators * static_cast<double>(iterations);
}

}  // namespace pbac::bench::internal
