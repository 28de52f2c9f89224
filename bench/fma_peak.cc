#include "bench/fma_peak.h"

#include "bench/fma_loops.h"
#include "bench/measure.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <string>

namespace pbac::bench {
namespace {

using Loop = double (*)(long);

// GFLOP/s of `loop` on every pool thread at once: one chunk per thread; each chunk waits until
// all have started (so that they really run together, not one after another on a thread whose
// neighbour has not woken yet), then times its own loop. The rates of the concurrent loops add.
// A chunk that waited a second for the others goes on alone (a pool that cannot run them all at
// once then reports what it can do).
double RunOnAllThreads(core::ThreadPool& pool, Loop loop, long iterations) {
  const int threads = pool.num_threads();
  std::vector<double> gflops(static_cast<size_t>(threads));
  std::atomic<int> started{0};
  pool.ParallelFor(threads, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      started.fetch_add(1);
      const auto wait_start = std::chrono::steady_clock::now();
      while (started.load() < threads &&
             std::chrono::steady_clock::now() - wait_start < std::chrono::seconds(1)) {
      }
      const auto start = std::chrono::steady_clock::now();
      const double flops = loop(iterations);
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      gflops[static_cast<size_t>(t)] = flops / seconds * 1e-9;
    }
  });
  double total = 0;
  for (double g : gflops) total += g;
  return total;
}

double PeakOf(core::ThreadPool& pool, Loop loop) {
  // Calibrate to about 10 ms per run on one thread, then keep the best of 20 runs: the peak is
  // what the machine can do at best, and a shared machine's slow spells last longer than one run.
  long iterations = 1 << 16;
  for (;;) {
    const auto start = std::chrono::steady_clock::now();
    loop(iterations);
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > 0.0025 ||
        iterations > (1L << 40)) {
      iterations *= 4;
      break;
    }
    iterations *= 2;
  }
  double best = 0;
  for (int run = 0; run < 20; ++run) best = std::max(best, RunOnAllThreads(pool, loop, iterations));
  return best;
}

}  // namespace

const std::vector<FmaPeak>& MeasureFmaPeaks(core::ThreadPool& pool) {
  static std::mutex mutex;
  static std::map<int, std::vector<FmaPeak>> by_threads;
  const std::lock_guard<std::mutex> lock(mutex);
  auto found = by_threads.find(pool.num_threads());
  if (found != by_threads.end()) return found->second;
  std::vector<FmaPeak> peaks;
#ifdef PBAC_HAVE_AVX2
  if (core::CpuSupports(core::Isa::kAvx2Fma)) {
    peaks.push_back({core::Isa::kAvx2Fma, PeakOf(pool, &internal::FmaLoopAvx2)});
  }
#endif
#ifdef PBAC_HAVE_AVX512
  if (core::CpuSupports(core::Isa::kAvx512)) {
    peaks.push_back({core::Isa::kAvx512, PeakOf(pool, &internal::FmaLoopAvx512)});
  }
#endif
  return by_threads.emplace(pool.num_threads(), std::move(peaks)).first->second;
}

nlohmann::json FmaPeaksJson(const std::vector<FmaPeak>& peaks) {
  nlohmann::json out = nlohmann::json::object();
  for (const FmaPeak& p : peaks) out[std::string(core::IsaName(p.isa))] = p.gflops;
  return out;
}

nlohmann::json ShareOfPeak(const Stat& gflops, const std::vector<FmaPeak>& peaks) {
  if (peaks.empty()) return nullptr;
  const double peak = peaks.back().gflops;
  return ToJson({gflops.median / peak, gflops.min / peak, gflops.max / peak});
}

}  // namespace pbac::bench
