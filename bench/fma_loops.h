// Private to bench/fma_peak.cc: one thread's FMA loop per ISA, each in its own translation unit
// compiled with that ISA's flags (fma_peak_avx2.cc, fma_peak_avx512.cc), which include only this.
#pragma once

namespace pbac::bench::internal {

// `iterations` rounds of independent vector FMAs (12 accumulators for AVX2, 16 for AVX-512: at
// least the 8 that two pipes of latency 4 need, and no register spills); returns the flops done.
double FmaLoopAvx2(long iterations);
double FmaLoopAvx512(long iterations);

}  // namespace pbac::bench::internal
