// No allocation by pbac's own code inside an update, for every algorithm: after a few warm-up
// updates (per-thread kernel scratch, the thread pool's first tasks), whole updates on 1 and 2
// threads make no call to operator new. Counted by replacing the global operator new in this
// test binary; oneDNN's GEMM allocates its packing buffers with malloc (kernels/gemm.h states
// it), which this does not count. Runs on every ISA (agents_update_allocation_test_<isa>).
#include <atomic>
#include <cstdlib>
#include <new>
#include <string>

#include <gtest/gtest.h>

#include "agents/registry.h"
#include "agents/replay_buffer.h"
#include "bench/bench_agent.h"
#include "bench/update_floor.h"
#include "core/parallel.h"

namespace {
std::atomic<bool> counting{false};
std::atomic<long> allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, std::align_val_t align) {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1);
  const std::size_t a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t align) { return operator new(size, align); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace pbac {
namespace {

TEST(UpdateAllocations, NoneInsideUpdatesOfAnyAlgorithm) {
  for (const std::string& name : agents::AlgorithmNames()) {
    for (int threads : {1, 2}) {
      SCOPED_TRACE(name + ", " + std::to_string(threads) + " thread(s)");
      const bench::BenchAgent made =
          bench::MakeBenchAgent({.agent = name, .batch_size = 32, .width = 16});
      auto agent = made.config->Make({.obs_dim = 5, .act_dim = 2});
      agents::SampledBatch batch(32, 5, 2, agent->insertion_mask_width());
      bench::FillRandomBatch(batch);
      core::ThreadPool pool(threads);
      // Warm-up: the kernels' per-thread scratch grows on a thread's first task of each size, so
      // every pool thread must have run them; 20 updates make that all but certain on 2 threads
      // even on a loaded machine (4 were once not enough under a parallel ctest).
      for (int i = 0; i < 20; ++i) agent->Update(pool, batch, nullptr);
      allocations = 0;
      counting = true;
      for (int i = 0; i < 6; ++i) agent->Update(pool, batch, nullptr);  // odd and even: delays
      counting = false;
      EXPECT_EQ(allocations.load(), 0);
    }
  }
}

// The counter itself works (a test that could not fail would prove nothing).
TEST(UpdateAllocations, CounterSeesAnAllocation) {
  allocations = 0;
  counting = true;
  auto* v = new std::string(100, 'x');
  counting = false;
  delete v;
  EXPECT_GE(allocations.load(), 1);
}

}  // namespace
}  // namespace pbac
