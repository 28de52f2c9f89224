// The one thread pool of a process, a facade over a oneTBB task arena.
//
//   core::ThreadPool pool(2);                   // created once by the app, passed by reference
//   pool.ParallelFor(num_envs, /*chunk_size=*/4, [&](int64_t begin, int64_t end) {
//     for (int64_t i = begin; i < end; ++i) StepEnv(i);
//   });
//
// Contract:
// - ParallelFor splits [0, n) into the fixed chunks [c*chunk_size, min((c+1)*chunk_size, n)),
//   c = 0 .. ChunkCount-1, and calls fn once per chunk. The chunking depends only on n and
//   chunk_size, never on the thread count, so code that writes each chunk's results to its own
//   slots (and reduces per-chunk partials in chunk order) is byte-identical for any thread count.
// - Chunks run concurrently and in no particular order. ParallelFor returns when all are done.
// - An exception thrown by fn cancels the chunks not yet started and is rethrown in the caller
//   after the running ones finish; nothing is left running.
// - With one thread everything runs inline on the caller, chunks in order.
// - Every chunk runs with denormals flushed to zero (x86 MXCSR FTZ and DAZ), whichever thread
//   runs it; the caller's floating-point mode is untouched outside the chunks.
// - Library code never creates threads: it receives a ThreadPool&. No TBB header leaks out.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/function_ref.h"

namespace pbac::core {

// The work of a one-thread pool as it ran: the seconds of every chunk of every top-level
// ParallelFor (nested calls run inside a chunk and are counted there), in call and chunk order.
// Benchmarks model from it how the same work would spread over more threads.
struct ParallelTrace {
  std::vector<std::vector<double>> regions;
};

class ThreadPool {
 public:
  // num_threads >= 1, counting the calling thread.
  explicit ThreadPool(int num_threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int num_threads() const { return num_threads_; }

  // chunk_size >= 1. No intermediate overflows, whatever n and chunk_size are.
  static int64_t ChunkCount(int64_t n, int64_t chunk_size) {
    return n <= 0 ? 0 : (n - 1) / chunk_size + 1;
  }

  // chunk_size >= 1. See the contract above.
  void ParallelFor(int64_t n, int64_t chunk_size, FunctionRef<void(int64_t, int64_t)> fn);

  // Index in [0, num_threads) of the calling thread while inside ParallelFor (0 outside), for
  // per-thread scratch only, never for results.
  int CurrentThreadIndex() const;

  // Records every top-level ParallelFor's chunk times into `trace` (null: stop). One-thread
  // pools only (chunks then run in order on the caller; anything else throws kInternal). The
  // timing adds two clock reads per chunk and changes no result.
  void SetTrace(ParallelTrace* trace);

  // Number of hardware threads this process may use.
  static int HardwareConcurrency();
  // The most threads a pool may have: kThreadsPerHardwareThread x HardwareConcurrency(). The one
  // bound behind RequireValidThreadCount and the range (and help text) of system.threads.
  static constexpr int kThreadsPerHardwareThread = 4;
  static int MaxThreadCount();
  // Throws core::Error(kUsage) naming `key` unless 1 <= threads <= MaxThreadCount().
  static void RequireValidThreadCount(const char* key, int threads);
  // The threading library behind the pool, e.g. "oneTBB 2021.8.0 (runtime 2021.8.0)", for run
  // metadata.
  static std::string VersionString();

 private:
  struct Impl;
  int num_threads_;
  std::unique_ptr<Impl> impl_;
  ParallelTrace* trace_ = nullptr;
  int trace_depth_ = 0;  // ParallelFor calls in progress while tracing
};

}  // namespace pbac::core
