// core/parallel.h: fixed chunking, determinism across thread counts, exceptions.
#include "core/parallel.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/rng.h"

namespace pbac::core {
namespace {

using Chunk = std::pair<int64_t, int64_t>;

std::vector<Chunk> ExpectedChunks(int64_t n, int64_t chunk) {
  std::vector<Chunk> out;
  for (int64_t c = 0; c * chunk < n; ++c) out.emplace_back(c * chunk, std::min((c + 1) * chunk, n));
  return out;
}

TEST(ThreadPool, ChunkCount) {
  EXPECT_EQ(ThreadPool::ChunkCount(0, 1), 0);
  EXPECT_EQ(ThreadPool::ChunkCount(-5, 3), 0);
  EXPECT_EQ(ThreadPool::ChunkCount(1, 1), 1);
  EXPECT_EQ(ThreadPool::ChunkCount(7, 3), 3);
  EXPECT_EQ(ThreadPool::ChunkCount(6, 3), 2);
  EXPECT_EQ(ThreadPool::ChunkCount(1000, 64), 16);
  EXPECT_EQ(ThreadPool::ChunkCount(64, 2000), 1);
  constexpr int64_t kMax = std::numeric_limits<int64_t>::max();
  EXPECT_EQ(ThreadPool::ChunkCount(5, kMax), 1);
  EXPECT_EQ(ThreadPool::ChunkCount(kMax, kMax), 1);
  EXPECT_EQ(ThreadPool::ChunkCount(kMax, 2), kMax / 2 + 1);
}

TEST(ThreadPool, CoversEveryIndexOnceWithExactChunks) {
  for (int threads : {1, 2, 4}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.num_threads(), threads);
    for (int64_t n : {0, 1, 7, 64, 1000}) {
      for (int64_t chunk : {1, 3, 64, 2000}) {
        std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
        std::mutex mutex;
        std::vector<Chunk> chunks;
        pool.ParallelFor(n, chunk, [&](int64_t begin, int64_t end) {
          for (int64_t i = begin; i < end; ++i) hits[static_cast<size_t>(i)].fetch_add(1);
          std::lock_guard<std::mutex> lock(mutex);
          chunks.emplace_back(begin, end);
        });
        for (int64_t i = 0; i < n; ++i) {
          ASSERT_EQ(hits[static_cast<size_t>(i)].load(), 1)
              << "index " << i << " n " << n << " chunk " << chunk << " threads " << threads;
        }
        std::sort(chunks.begin(), chunks.end());
        EXPECT_EQ(chunks, ExpectedChunks(n, chunk))
            << "n " << n << " chunk " << chunk << " threads " << threads;
        EXPECT_EQ(static_cast<int64_t>(chunks.size()), ThreadPool::ChunkCount(n, chunk));
      }
    }
  }
}

TEST(ThreadPool, HugeChunkSizeIsOneChunk) {
  constexpr int64_t kMax = std::numeric_limits<int64_t>::max();
  for (int threads : {1, 2}) {
    ThreadPool pool(threads);
    for (int64_t chunk : {kMax, kMax - 1, kMax / 2 + 1}) {
      std::vector<Chunk> chunks;
      pool.ParallelFor(5, chunk,
                       [&](int64_t begin, int64_t end) { chunks.emplace_back(begin, end); });
      EXPECT_EQ(chunks, (std::vector<Chunk>{{0, 5}})) << "chunk " << chunk;
    }
  }
}

TEST(ThreadPool, SingleThreadRunsChunksInOrderInline) {
  ThreadPool pool(1);
  const auto caller = std::this_thread::get_id();
  std::vector<Chunk> chunks;
  bool all_inline = true;
  pool.ParallelFor(10, 3, [&](int64_t begin, int64_t end) {
    all_inline = all_inline && std::this_thread::get_id() == caller;
    chunks.emplace_back(begin, end);
  });
  EXPECT_TRUE(all_inline);
  EXPECT_EQ(chunks, (std::vector<Chunk>{{0, 3}, {3, 6}, {6, 9}, {9, 10}}));
}

// Per-index results (each from its own RNG stream) are byte-identical for any thread count.
std::vector<double> PerIndexResults(int threads, int64_t n, int64_t chunk) {
  ThreadPool pool(threads);
  std::vector<double> out(static_cast<size_t>(n), -1.0);
  pool.ParallelFor(n, chunk, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      RngStream rng(17, StreamPurpose::kTest, static_cast<uint64_t>(i));
      double acc = 0;
      for (int k = 0; k < 20; ++k) acc += rng.Normal() * std::sin(static_cast<double>(i + k));
      out[static_cast<size_t>(i)] = acc;
    }
  });
  return out;
}

TEST(ThreadPool, PerIndexResultsByteIdenticalAcrossThreadCounts) {
  for (int64_t chunk : {1, 7, 64}) {
    const std::vector<double> one = PerIndexResults(1, 1000, chunk);
    ASSERT_EQ(std::count(one.begin(), one.end(), -1.0), 0);
    for (int threads : {2, 4}) {
      const std::vector<double> many = PerIndexResults(threads, 1000, chunk);
      ASSERT_EQ(many.size(), one.size());
      EXPECT_EQ(std::memcmp(one.data(), many.data(), one.size() * sizeof(double)), 0)
          << threads << " threads, chunk " << chunk;
    }
  }
}

// Values spanning many magnitudes, so that float addition order changes the sum.
std::vector<float> OrderSensitiveValues(int64_t n) {
  RngStream rng(5, StreamPurpose::kTest, 0);
  std::vector<float> v(static_cast<size_t>(n));
  for (auto& x : v) {
    const float magnitude = std::ldexp(1.0f, static_cast<int>(rng.UniformInt(40)) - 20);
    x = magnitude * (rng.UniformFloat() - 0.5f);
  }
  return v;
}

float ChunkedSum(ThreadPool& pool, const std::vector<float>& v, int64_t chunk) {
  const int64_t n = static_cast<int64_t>(v.size());
  std::vector<float> partial(static_cast<size_t>(ThreadPool::ChunkCount(n, chunk)), 0.0f);
  pool.ParallelFor(n, chunk, [&](int64_t begin, int64_t end) {
    float s = 0.0f;
    for (int64_t i = begin; i < end; ++i) s += v[static_cast<size_t>(i)];
    partial[static_cast<size_t>(begin / chunk)] = s;
  });
  float total = 0.0f;
  for (float p : partial) total += p;  // chunk order
  return total;
}

TEST(ThreadPool, ChunkOrderReductionIsBitIdenticalAcrossThreadCounts) {
  const std::vector<float> v = OrderSensitiveValues(100'000);
  // The sum really is order-sensitive: forward, backward and chunked orders disagree.
  float forward = 0.0f, backward = 0.0f;
  for (float x : v) forward += x;
  for (auto it = v.rbegin(); it != v.rend(); ++it) backward += *it;
  ASSERT_NE(forward, backward);

  ThreadPool pool1(1), pool2(2), pool4(4);
  for (int64_t chunk : {1, 3, 1000, 4096}) {
    const float s1 = ChunkedSum(pool1, v, chunk);
    for (int repeat = 0; repeat < 3; ++repeat) {
      const float s2 = ChunkedSum(pool2, v, chunk);
      const float s4 = ChunkedSum(pool4, v, chunk);
      EXPECT_EQ(std::memcmp(&s1, &s2, sizeof(float)), 0) << "chunk " << chunk << ": " << s1
                                                          << " vs " << s2;
      EXPECT_EQ(std::memcmp(&s1, &s4, sizeof(float)), 0) << "chunk " << chunk << ": " << s1
                                                          << " vs " << s4;
    }
  }
}

struct ChunkFailure : std::runtime_error {
  ChunkFailure(const std::string& what, int64_t chunk_begin)
      : std::runtime_error(what), begin(chunk_begin) {}
  int64_t begin;
};

TEST(ThreadPool, ExceptionPropagatesAndPoolStaysUsable) {
  for (int threads : {1, 2, 4}) {
    ThreadPool pool(threads);
    std::atomic<int> in_flight{0};
    std::atomic<int> max_after{0};
    try {
      pool.ParallelFor(200, 2, [&](int64_t begin, int64_t) {
        in_flight.fetch_add(1);
        std::this_thread::sleep_for(std::chrono::microseconds(200));
        if (begin == 40) {
          in_flight.fetch_sub(1);
          throw ChunkFailure("chunk at 40 failed", begin);
        }
        in_flight.fetch_sub(1);
      });
      ADD_FAILURE() << "no exception, " << threads << " threads";
    } catch (const ChunkFailure& e) {
      EXPECT_STREQ(e.what(), "chunk at 40 failed");
      EXPECT_EQ(e.begin, 40);
      // Nothing is left running once ParallelFor has returned.
      max_after = in_flight.load();
    }
    EXPECT_EQ(max_after.load(), 0);

    // core::Error keeps its kind and message.
    try {
      pool.ParallelFor(50, 1, [&](int64_t begin, int64_t) {
        if (begin == 7) Fail(ErrorKind::kNumerical, "env {} diverged", begin);
      });
      ADD_FAILURE() << "no exception, " << threads << " threads";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kNumerical);
      EXPECT_STREQ(e.what(), "env 7 diverged");
    }

    // Usable afterwards.
    std::vector<std::atomic<int>> hits(300);
    pool.ParallelFor(300, 7, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) hits[static_cast<size_t>(i)].fetch_add(1);
    });
    for (const auto& h : hits) ASSERT_EQ(h.load(), 1);
  }
}

TEST(ThreadPool, SingleThreadStopsAtTheFailingChunk) {
  ThreadPool pool(1);
  std::vector<int64_t> started;
  EXPECT_THROW(pool.ParallelFor(10, 1,
                                [&](int64_t begin, int64_t) {
                                  started.push_back(begin);
                                  if (begin == 3) throw std::logic_error("stop");
                                }),
               std::logic_error);
  EXPECT_EQ(started, (std::vector<int64_t>{0, 1, 2, 3}));
}

TEST(ThreadPool, InvalidArguments) {
  for (int threads : {0, -1}) {
    try {
      ThreadPool pool(threads);
      ADD_FAILURE() << "no throw for " << threads;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kUsage);
      EXPECT_NE(std::string(e.what()).find(std::to_string(threads)), std::string::npos);
    }
  }
  ThreadPool pool(2);
  bool called = false;
  try {
    pool.ParallelFor(10, 0, [&](int64_t, int64_t) { called = true; });
    ADD_FAILURE() << "no throw for chunk_size 0";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInternal);
  }
  EXPECT_FALSE(called);
}

TEST(ThreadPool, CurrentThreadIndexInRange) {
  for (int threads : {1, 2, 4}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.CurrentThreadIndex(), 0);
    std::atomic<int> bad{0};
    std::mutex mutex;
    std::vector<int> seen;
    pool.ParallelFor(256, 1, [&](int64_t, int64_t) {
      const int index = pool.CurrentThreadIndex();
      if (index < 0 || index >= threads) bad.fetch_add(1);
      std::this_thread::sleep_for(std::chrono::microseconds(50));
      std::lock_guard<std::mutex> lock(mutex);
      seen.push_back(index);
    });
    EXPECT_EQ(bad.load(), 0) << threads << " threads";
    EXPECT_EQ(seen.size(), 256u);
    EXPECT_EQ(pool.CurrentThreadIndex(), 0);  // back outside
  }
  EXPECT_GE(ThreadPool::HardwareConcurrency(), 1);
}

}  // namespace
}  // namespace pbac::core

namespace pbac::core {
namespace {

// A product in the denormal range, computed at run time.
float DenormalProduct() {
  volatile float a = 1e-30f, b = 1e-10f;
  return a * b;  // 1e-40: denormal
}

// Chunks run with denormals flushed (FTZ/DAZ) on every thread, the caller's mode is unchanged
// outside them.
TEST(ThreadPool, ChunksFlushDenormalsAndRestoreTheCallersMode) {
#if defined(__x86_64__) || defined(__i386__)
  ASSERT_NE(DenormalProduct(), 0.0f) << "the test thread itself must not flush";
  for (int threads : {1, 2, 4}) {
    ThreadPool pool(threads);
    std::vector<float> inside(64, -1.0f);
    pool.ParallelFor(64, 1, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) inside[size_t(i)] = DenormalProduct();
    });
    for (float v : inside) EXPECT_EQ(v, 0.0f) << threads << " threads";
    EXPECT_NE(DenormalProduct(), 0.0f) << "caller's mode after ParallelFor, " << threads;
  }
#else
  GTEST_SKIP() << "x86 only";
#endif
}

}  // namespace
}  // namespace pbac::core
