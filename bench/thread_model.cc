#include "bench/thread_model.h"

#include <algorithm>
#include <functional>
#include <queue>

#include "core/error.h"

namespace pbac::bench {

double ListScheduleMakespan(const std::vector<double>& chunks, int threads) {
  PBAC_CHECK(threads >= 1, "ListScheduleMakespan: {} threads", threads);
  // Min-heap of the times at which each thread frees.
  std::priority_queue<double, std::vector<double>, std::greater<>> free_at;
  for (int t = 0; t < threads; ++t) free_at.push(0.0);
  double makespan = 0;
  for (double chunk : chunks) {
    const double start = free_at.top();
    free_at.pop();
    free_at.push(start + chunk);
    makespan = std::max(makespan, start + chunk);
  }
  return makespan;
}

namespace {

double ChunkSeconds(const core::ParallelTrace& trace) {
  double total = 0;
  for (const auto& region : trace.regions) {
    for (double c : region) total += c;
  }
  return total;
}

}  // namespace

std::vector<ThreadModelPoint> ModelThreads(const core::ParallelTrace& trace, double wall_seconds,
                                           int64_t updates, const std::vector<int>& thread_counts) {
  PBAC_CHECK(updates >= 1 && wall_seconds > 0, "ModelThreads: {} updates in {} s", updates,
             wall_seconds);
  const double serial = std::max(0.0, wall_seconds - ChunkSeconds(trace));
  std::vector<ThreadModelPoint> points;
  for (int threads : thread_counts) {
    double seconds = serial;
    for (const auto& region : trace.regions) seconds += ListScheduleMakespan(region, threads);
    const double per_update = seconds / static_cast<double>(updates);
    const double speedup = wall_seconds / seconds;
    points.push_back({threads, per_update, speedup, speedup / threads});
  }
  return points;
}

nlohmann::json ThreadModelJson(const core::ParallelTrace& trace, double wall_seconds,
                               int64_t updates, const std::vector<int>& thread_counts) {
  size_t max_chunks = 0;
  for (const auto& region : trace.regions) max_chunks = std::max(max_chunks, region.size());
  nlohmann::json points = nlohmann::json::array();
  for (const ThreadModelPoint& p : ModelThreads(trace, wall_seconds, updates, thread_counts)) {
    points.push_back({{"threads", p.threads},
                      {"updates_per_s", 1.0 / p.seconds_per_update},
                      {"speedup", p.speedup},
                      {"efficiency", p.efficiency}});
  }
  return {{"serial_share", std::max(0.0, wall_seconds - ChunkSeconds(trace)) / wall_seconds},
          {"regions_per_update",
           static_cast<double>(trace.regions.size()) / static_cast<double>(updates)},
          {"max_chunks_per_region", max_chunks},
          {"points", points}};
}

}  // namespace pbac::bench
