// The machine's FP32 limit, measured: a dependent-free FMA loop per ISA (bench/fma_loops.h), run
// on every thread of the pool at once. Benchmarks report their GFLOP/s as a share of the best ISA's peak.
//
//   const std::vector<bench::FmaPeak> peaks = bench::MeasureFmaPeaks(pool);
//   double share = gflops / peaks.back().gflops;   // the best ISA comes last
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "bench/measure.h"
#include "core/cpu_features.h"
#include "core/parallel.h"

namespace pbac::bench {

struct FmaPeak {
  core::Isa isa;
  double gflops;  // on all of the pool's threads together
};

// Every vector ISA this CPU and build support (AVX2+FMA, AVX-512), in increasing order; empty on
// a CPU without AVX2+FMA. Measured once per thread count in a process (about 0.2 s per ISA) and
// then remembered: the best of 20 runs of about 10 ms each.
const std::vector<FmaPeak>& MeasureFmaPeaks(core::ThreadPool& pool);

// {"avx2+fma": GFLOP/s, "avx512": GFLOP/s} for the JSON of a measurement.
nlohmann::json FmaPeaksJson(const std::vector<FmaPeak>& peaks);
// {"median", "min", "max"} of gflops over the best ISA's peak (peaks.back()); null when empty.
nlohmann::json ShareOfPeak(const Stat& gflops, const std::vector<FmaPeak>& peaks);

}  // namespace pbac::bench
