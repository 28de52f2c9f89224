// No allocation by pbac's own code inside an update, for every algorithm: after warm-up updates
// (the kernels' per-thread scratch grows on a thread's first task of each size), whole updates
// on a one-thread pool make no call to operator new. On more threads which thread first runs
// which task (and when a pool worker first joins, with its own set-up) depends on timing, so
// the count there is not deterministic and is not asserted. Counted by replacing the global operator new in this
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
    SCOPED_TRACE(name);
    const bench::BenchAgent made =
        bench::MakeBenchAgent({.agent = name, .batch_size = 32, .width = 16});
    auto agent = made.config->Make({.obs_dim = 5, .act_dim = 2, .batch_size = made.batch_size});
    agents::SampledBatch batch(made.batch_size, 5, 2, agent->insertion_mask_width());
    bench::FillRandomBatch(batch);
    core::ThreadPool pool(1);
    for (int i = 0; i < 3; ++i) agent->Update(pool, batch, nullptr);  // warm-up
    allocations = 0;
    counting = true;
    for (int i = 0; i < 6; ++i) agent->Update(pool, batch, nullptr);  // odd and even: delays
    counting = false;
    EXPECT_EQ(allocations.load(), 0);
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
