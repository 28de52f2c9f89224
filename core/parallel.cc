#include "core/parallel.h"

#include <algorithm>

#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include "core/error.h"

namespace pbac::core {

struct ThreadPool::Impl {
  explicit Impl(int num_threads) : arena(num_threads) {}
  tbb::task_arena arena;
};

ThreadPool::ThreadPool(int num_threads) : num_threads_(num_threads) {
  if (num_threads < 1) Fail(ErrorKind::kUsage, "thread count is {}; expected >= 1", num_threads);
  if (num_threads > 1) impl_ = std::make_unique<Impl>(num_threads);
}

ThreadPool::~ThreadPool() = default;

void ThreadPool::ParallelFor(int64_t n, int64_t chunk_size,
                             FunctionRef<void(int64_t, int64_t)> fn) {
  PBAC_CHECK(chunk_size >= 1, "chunk_size {} < 1", chunk_size);
  const int64_t num_chunks = ChunkCount(n, chunk_size);
  auto run_chunk = [&](int64_t c) { fn(c * chunk_size, std::min(n, (c + 1) * chunk_size)); };
  if (!impl_ || num_chunks <= 1) {
    for (int64_t c = 0; c < num_chunks; ++c) run_chunk(c);
    return;
  }
  impl_->arena.execute([&] {
    // simple_partitioner with grain 1: exactly one task per chunk, chunks never merged or split.
    tbb::parallel_for(
        tbb::blocked_range<int64_t>(0, num_chunks, 1),
        [&](const tbb::blocked_range<int64_t>& r) {
          for (int64_t c = r.begin(); c < r.end(); ++c) run_chunk(c);
        },
        tbb::simple_partitioner());
  });
}

int ThreadPool::CurrentThreadIndex() const {
  if (!impl_) return 0;
  const int index = tbb::this_task_arena::current_thread_index();
  return index == tbb::task_arena::not_initialized ? 0 : index;
}

int ThreadPool::HardwareConcurrency() { return tbb::info::default_concurrency(); }

}  // namespace pbac::core
