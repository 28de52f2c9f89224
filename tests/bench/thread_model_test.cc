// bench/thread_model.h: list scheduling against hand-computed makespans, and the model from a
// real traced one-thread pool (core::ParallelTrace) against the work it was given.
#include "bench/thread_model.h"

#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "core/error.h"

namespace pbac::bench {
namespace {

TEST(ListSchedule, HandComputedMakespans) {
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({}, 4), 0.0);
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({1, 2, 3}, 1), 6.0);
  // In order, each to the thread that frees first: 3 -> t0 (free at 3), 2 -> t1 (2), 1 -> t1 (3),
  // 2 -> t0 or t1, both free at 3 -> 5. (The optimum, {3, 1} and {2, 2}, would be 4.)
  EXPECT_DOUBLE_EQ(ListScheduleMakespan({3, 2, 1, 2}, 2), 5.0);
  // Ten equal chunks on 16 threads: one round.
  EXPECT_DOUBLE_EQ(ListScheduleMakespan(std::vector<double>(10, 1.0), 16), 1.0);
  // ... on 4 threads: three rounds.
  EXPECT_DOUBLE_EQ(ListScheduleMakespan(std::vector<double>(10, 1.0), 4), 3.0);
}

TEST(ThreadModel, SerialPartsAndRegionsAdd) {
  core::ParallelTrace trace;
  trace.regions = {{1, 1, 1, 1}, {2, 2}};  // 8 s of chunks
  // Wall 10 s for 2 updates: 2 s serial. On 2 threads: 2 + 2 + 2 = 6 s; on 4: 2 + 1 + 2 = 5 s.
  const auto points = ModelThreads(trace, 10.0, 2, {1, 2, 4});
  ASSERT_EQ(points.size(), 3u);
  EXPECT_DOUBLE_EQ(points[0].seconds_per_update, 5.0);
  EXPECT_DOUBLE_EQ(points[0].speedup, 1.0);
  EXPECT_DOUBLE_EQ(points[1].seconds_per_update, 3.0);
  EXPECT_DOUBLE_EQ(points[1].efficiency, 10.0 / 6.0 / 2.0);
  EXPECT_DOUBLE_EQ(points[2].seconds_per_update, 2.5);
  const nlohmann::json j = ThreadModelJson(trace, 10.0, 2, {2});
  EXPECT_DOUBLE_EQ(j["serial_share"].get<double>(), 0.2);
  EXPECT_DOUBLE_EQ(j["regions_per_update"].get<double>(), 1.0);
  EXPECT_EQ(j["max_chunks_per_region"].get<int>(), 4);
  EXPECT_DOUBLE_EQ(j["points"][0]["updates_per_s"].get<double>(), 1.0 / 3.0);
}

void Sleep(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

// A one-thread pool records each top-level region's chunks in order (a nested region is part of
// its chunk), and the model of that work predicts what the chunk times imply.
TEST(ThreadModel, FromATracedPool) {
  core::ThreadPool pool(1);
  core::ParallelTrace trace;
  pool.SetTrace(&trace);
  const auto start = std::chrono::steady_clock::now();
  pool.ParallelFor(4, 1, [&](int64_t, int64_t) { Sleep(10); });
  Sleep(10);  // serial
  pool.ParallelFor(2, 1, [&](int64_t, int64_t) {
    pool.ParallelFor(2, 1, [&](int64_t, int64_t) { Sleep(5); });
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  pool.SetTrace(nullptr);
  pool.ParallelFor(3, 1, [](int64_t, int64_t) {});  // not recorded
  ASSERT_EQ(trace.regions.size(), 2u);
  ASSERT_EQ(trace.regions[0].size(), 4u);
  ASSERT_EQ(trace.regions[1].size(), 2u);
  for (double c : trace.regions[0]) EXPECT_GE(c, 0.010);
  for (double c : trace.regions[1]) EXPECT_GE(c, 0.010);  // two nested 5 ms chunks each
  const auto points = ModelThreads(trace, wall, 1, {4});
  // On 4 threads: 10 ms + serial 10 ms + 10 ms, plus whatever the sleeps overran by.
  EXPECT_GE(points[0].seconds_per_update, 0.030);
  EXPECT_LT(points[0].seconds_per_update, wall);
  EXPECT_GT(points[0].speedup, 1.5);
  EXPECT_LE(points[0].speedup, 4.0);
}

TEST(ThreadModel, TraceIsForOneThreadPoolsOnly) {
  core::ThreadPool pool(2);
  core::ParallelTrace trace;
  EXPECT_THROW(pool.SetTrace(&trace), core::Error);
}

}  // namespace
}  // namespace pbac::bench
