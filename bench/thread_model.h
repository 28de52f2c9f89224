// How an update would scale to thread counts this machine does not have: its work is run on one
// thread with every parallel region's chunks timed (core::ParallelTrace), and each region's
// makespan on P threads is predicted by list scheduling (chunks in order, each to the thread
// that frees first, as the pool's work stealing approximates), with the time outside regions
// (the serial parts) added unchanged. The prediction ignores what more threads add (task
// hand-off, shared caches and memory bandwidth): it is an upper bound on the speed-up.
//
//   core::ParallelTrace trace;  ... run n updates on a traced one-thread pool ...
//   auto points = bench::ModelThreads(trace, wall_seconds, n, {4, 8, 16, 32, 64});
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "core/parallel.h"

namespace pbac::bench {

// The makespan of `chunks` (seconds, in order) on `threads` threads by list scheduling.
double ListScheduleMakespan(const std::vector<double>& chunks, int threads);

struct ThreadModelPoint {
  int threads;
  double seconds_per_update;  // predicted
  double speedup;             // over the traced one-thread time
  double efficiency;          // speedup / threads
};

// `wall_seconds`: the traced run's wall time for `updates` updates (serial parts = wall time
// minus every chunk's time).
std::vector<ThreadModelPoint> ModelThreads(const core::ParallelTrace& trace, double wall_seconds,
                                           int64_t updates, const std::vector<int>& thread_counts);

// {"serial_share": ..., "regions_per_update": ..., "max_chunks_per_region": ...,
//  "points": [{"threads", "updates_per_s", "speedup", "efficiency"}, ...]}
nlohmann::json ThreadModelJson(const core::ParallelTrace& trace, double wall_seconds,
                               int64_t updates, const std::vector<int>& thread_counts);

}  // namespace pbac::bench
