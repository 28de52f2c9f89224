#include "core/parallel.h"

#include <algorithm>
#include <chrono>

#if defined(__x86_64__) || defined(__i386__)
#include <xmmintrin.h>
#endif

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>
#include <tbb/version.h>

#include "core/error.h"

namespace pbac::core {
namespace {

// Denormals off inside every chunk, on whichever thread runs it: results flushed to zero (FTZ)
// and denormal inputs read as zero (DAZ), for float and double SSE/AVX arithmetic alike. A
// denormal operand can cost a microcode assist of 100+ cycles per instruction on some CPUs, and
// training values such as Adam's second moments of tiny gradients fall there. The caller's own
// mode is restored when the chunk ends, so code outside ParallelFor keeps the thread's setting;
// code inside always runs with flushing, so results stay the same for any thread count.
class ScopedFlushDenormals {
 public:
#if defined(__x86_64__) || defined(__i386__)
  ScopedFlushDenormals() : saved_(_mm_getcsr()) { _mm_setcsr(saved_ | kFtzDaz); }
  ~ScopedFlushDenormals() { _mm_setcsr(saved_); }

 private:
  static constexpr unsigned kFtzDaz = 0x8040;  // MXCSR bits 15 (FTZ) and 6 (DAZ)
  unsigned saved_;
#endif
};

}  // namespace

struct ThreadPool::Impl {
  // TBB caps every arena at the machine's concurrency unless told otherwise; a pool asked for
  // more threads (e.g. 4 on 2 cores, for determinism tests) gets them by raising the cap for as
  // long as it lives.
  explicit Impl(int num_threads)
      : oversubscribe(num_threads > tbb::info::default_concurrency()
                          ? std::make_unique<tbb::global_control>(
                                tbb::global_control::max_allowed_parallelism, num_threads)
                          : nullptr),
        arena(num_threads) {}
  std::unique_ptr<tbb::global_control> oversubscribe;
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
  // c < num_chunks, so begin < n and begin + min(chunk_size, n - begin) <= n: no overflow even
  // when chunk_size is near INT64_MAX.
  auto run_chunk = [&](int64_t c) {
    const int64_t begin = c * chunk_size;
    const ScopedFlushDenormals flush;
    fn(begin, begin + std::min(chunk_size, n - begin));
  };
  if (trace_ != nullptr) {
    // One thread: chunks in order on the caller, each timed when this call is the outermost.
    const bool top = trace_depth_++ == 0;
    if (top) trace_->regions.emplace_back();
    try {
      for (int64_t c = 0; c < num_chunks; ++c) {
        const auto start = std::chrono::steady_clock::now();
        run_chunk(c);
        if (top) {
          trace_->regions.back().push_back(
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
        }
      }
    } catch (...) {
      --trace_depth_;
      throw;
    }
    --trace_depth_;
    return;
  }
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

void ThreadPool::SetTrace(ParallelTrace* trace) {
  PBAC_CHECK(num_threads_ == 1 || trace == nullptr,
             "SetTrace on a pool of {} threads (one-thread pools only)", num_threads_);
  trace_ = trace;
  trace_depth_ = 0;
}

int ThreadPool::CurrentThreadIndex() const {
  if (!impl_) return 0;
  const int index = tbb::this_task_arena::current_thread_index();
  return index == tbb::task_arena::not_initialized ? 0 : index;
}

int ThreadPool::HardwareConcurrency() { return tbb::info::default_concurrency(); }

int ThreadPool::MaxThreadCount() { return kThreadsPerHardwareThread * HardwareConcurrency(); }

void ThreadPool::RequireValidThreadCount(const char* key, int threads) {
  const int max_threads = MaxThreadCount();
  if (threads < 1 || threads > max_threads) {
    Fail(ErrorKind::kUsage, "{} = {}: expected an integer in [1, {}] ({} x the {} hardware threads)",
         key, threads, max_threads, kThreadsPerHardwareThread, HardwareConcurrency());
  }
}

std::string ThreadPool::VersionString() {
  return std::string("oneTBB ") + TBB_VERSION_STRING + " (runtime " + TBB_runtime_version() + ")";
}

}  // namespace pbac::core
