// kernels::Gemm while signals arrive. oneDNN 2.6's f32 GEMM kernels (the no-copy JIT kernels
// that its driver picks for the update's shapes, AVX2 and AVX-512 alike) point the stack
// pointer at their heap workspace while they run; a signal handler entered there would have its
// frame written over the heap (oneDNN issue #4845, fixed in 3.11.2). kernels::Gemm gives every
// calling thread an alternate signal stack, and core::SignalWatch's handlers run on it.
//
// The test: a thread sends SIGUSR1 (SignalWatch's checkpoint request) to the GEMM thread every
// few tens of microseconds while that thread multiplies and allocates; every product must stay
// equal to the first, the heap must survive, and the signals must really have been handled.
#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "core/rng.h"
#include "core/signals.h"
#include "kernels/gemm.h"

namespace pbac::kernels {
namespace {

std::vector<float> Random(size_t n, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 0);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.Uniform(-1.0, 1.0));
  return v;
}

TEST(GemmSignalTest, EveryCallingThreadHasAnAlternateSignalStack) {
  std::thread worker([] {
    stack_t before{};
    ASSERT_EQ(sigaltstack(nullptr, &before), 0);
    ASSERT_TRUE(before.ss_flags & SS_DISABLE) << "a new thread starts without one";
    const std::vector<float> a = Random(64 * 64, 1), b = Random(64 * 64, 2);
    std::vector<float> c(64 * 64);
    Gemm(Op::kNone, Op::kNone, 64, 64, 64, a.data(), 64, b.data(), 64, c.data(), 64);
    stack_t after{};
    ASSERT_EQ(sigaltstack(nullptr, &after), 0);
    EXPECT_FALSE(after.ss_flags & SS_DISABLE);
    EXPECT_GE(after.ss_size, size_t{64} << 10);
  });
  worker.join();
}

TEST(GemmSignalTest, SignalsDuringGemmLeaveResultsAndHeapIntact) {
  core::SignalWatch watch;  // SIGUSR1: counts a checkpoint request
  // Row-major (M, N, K) = (256, 256, 512), layer 2's forward at B = 256 after CReLU, and
  // (256, 512, 256): oneDNN runs both in its no-copy kernels with the workspace on the heap (K is
  // above what they keep on the stack), and without the alternate stack this loop aborts in
  // malloc within a second ("corrupted size vs. prev_size"), on AVX2 as on AVX-512.
  struct Shape {
    int m, n, k;
  };
  const Shape shapes[] = {{256, 256, 512}, {256, 512, 256}};
  std::vector<std::vector<float>> a, b, expected;
  for (const Shape& s : shapes) {
    a.push_back(Random(size_t(s.m) * s.k, 3));
    b.push_back(Random(size_t(s.k) * s.n, 4));
    expected.emplace_back(size_t(s.m) * s.n);
    Gemm(Op::kNone, Op::kNone, s.m, s.n, s.k, a.back().data(), s.k, b.back().data(), s.n,
         expected.back().data(), s.n);
  }

  const pthread_t target = pthread_self();
  std::atomic<bool> done{false};
  std::atomic<int64_t> sent{0};
  std::thread sender([&] {
    while (!done.load()) {
      pthread_kill(target, SIGUSR1);
      sent.fetch_add(1);
      std::this_thread::sleep_for(std::chrono::microseconds(20));
    }
  });
  int64_t calls = 0, handled = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (std::chrono::steady_clock::now() < until) {
    for (size_t i = 0; i < std::size(shapes); ++i) {
      const Shape& s = shapes[i];
      std::vector<float> c(size_t(s.m) * s.n);  // a fresh allocation next to oneDNN's
      Gemm(Op::kNone, Op::kNone, s.m, s.n, s.k, a[i].data(), s.k, b[i].data(), s.n, c.data(),
           s.n);
      ++calls;
      ASSERT_EQ(std::memcmp(c.data(), expected[i].data(), c.size() * sizeof(float)), 0)
          << "product " << i << " changed after " << calls << " calls and " << sent.load()
          << " signals";
    }
    handled += watch.checkpoint_requested();
  }
  done = true;
  sender.join();
  EXPECT_GT(sent.load(), 100);
  EXPECT_GT(handled, 10) << "the signals were not handled while the GEMMs ran";
  // A last round of allocations of every size class: malloc aborts on damaged metadata.
  std::vector<std::unique_ptr<char[]>> sweep;
  for (size_t bytes = 16; bytes < (size_t{1} << 22); bytes = bytes * 3 / 2 + 8) {
    sweep.emplace_back(new char[bytes]);
  }
  sweep.clear();
}

}  // namespace
}  // namespace pbac::kernels
