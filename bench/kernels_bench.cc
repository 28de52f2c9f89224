// Ensemble critic forward+backward against the GEMM-only floor, side by side in one run.
//
// BM_CriticFwdBwd/in_dim/num_critics/batch_size/threads: one critic update's network work
// (Forward with cache + Backward to parameter gradients, shared input, crelu + LayerNorm,
// 3 x 256) and, interleaved (alternating which goes first), exactly the same GEMMs alone through
// kernels::Gemm on the same shapes, split over members on the same pool: forward A·Wᵀ per layer,
// backward dZᵀ·A and dZ·W per layer (no input gradient). Counters:
//   gflops            our fused pass, counting the GEMM flops only
//   floor_gflops      the bare GEMMs
//   ratio_to_floor    median our time / median floor time per iteration (target <= 1.10 at K = 10, B = 256, 2 threads)
// BM_CriticForward/...: the forward pass alone (with the cache Backward needs) against the forward
// GEMMs alone: the cost of the bias, LayerNorm and activation epilogues. Same counters.
// Hopper, Ant and Humanoid critic inputs are obs + act = 14, 113 (105 + 8), 365 (348 + 17).
#include <vector>

#include <benchmark/benchmark.h>

#include "bench/fma_peak.h"
#include "bench/gemm_floor.h"
#include "bench/side_by_side.h"

#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/gemm.h"

namespace pbac {
namespace {


std::vector<float> Random(int64_t n, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 0);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.Uniform(-0.1, 0.1));
  return v;
}

// One critic pass (the forward, or the forward and the backward to parameter gradients) and
// the same GEMMs alone, side by side.
void CriticPassAgainstFloor(benchmark::State& state, bool with_backward) {
  const int in_dim = static_cast<int>(state.range(0));
  const int num_critics = static_cast<int>(state.range(1));
  const int batch = static_cast<int>(state.range(2));
  const int threads = static_cast<int>(state.range(3));
  const kernels::EnsembleMlpShape shape{.num_members = num_critics, .in_dim = in_dim,
                                        .hidden_dim = 256, .num_layers = 3, .out_dim = 1};
  const kernels::EnsembleMlp critic(shape);
  core::ThreadPool pool(threads);
  const auto params = Random(critic.num_params(), 1);
  const auto x = Random(int64_t{batch} * in_dim, 2);
  const auto d_q = Random(int64_t{num_critics} * batch, 3);
  std::vector<float> q(int64_t{num_critics} * batch), grads(critic.num_params());
  kernels::EnsembleWorkspace ws(critic, batch);
  bench::GemmFloor floor(shape, batch);

  auto run_ours = [&] {
    critic.Forward(params.data(), kernels::SharedInput(x.data(), batch), q.data(), &ws, pool);
    if (with_backward) {
      critic.Backward(params.data(), kernels::SharedInput(x.data(), batch), ws, d_q.data(),
                      grads.data(), {}, nullptr, pool);
    }
  };
  auto run_floor = [&] {
    floor.Forward(pool);
    if (with_backward) floor.BackwardParams(pool);
  };
  run_ours();  // warm-up: first touch of the workspace pages
  run_floor();
  bench::SideBySide timing;
  for (auto _ : state) {
    state.SetIterationTime(timing.Time(run_ours, run_floor));
    benchmark::DoNotOptimize(grads.data());
    benchmark::DoNotOptimize(q.data());
  }
  const double flops = floor.ForwardFlops() + (with_backward ? floor.BackwardParamsFlops() : 0.0);
  const double n = static_cast<double>(timing.iterations());
  state.counters["gflops"] = flops * n / timing.OursTotal() * 1e-9;
  state.counters["floor_gflops"] = flops * n / timing.BaselineTotal() * 1e-9;
  state.counters["ratio_to_floor"] = timing.OursMedian() / timing.BaselineMedian();
}

void BM_CriticFwdBwd(benchmark::State& state) { CriticPassAgainstFloor(state, true); }
void BM_CriticForward(benchmark::State& state) { CriticPassAgainstFloor(state, false); }

void CriticArgs(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    for (int in_dim : {14, 113, 365}) {
      for (int batch : {256, 1024}) {
        for (int k : {2, 5, 10, 20}) b->Args({in_dim, k, batch, threads});
      }
    }
  }
  b->ArgNames({"in_dim", "num_critics", "batch_size", "threads"})
      ->UseManualTime()
      ->MinTime(0.3)
      ->Unit(benchmark::kMillisecond);
}

BENCHMARK(BM_CriticFwdBwd)->Apply(CriticArgs);
BENCHMARK(BM_CriticForward)->Apply(CriticArgs);

// BM_Gemm/m/n/k/op: one kernels::Gemm on one thread (oneDNN, or our loops when a dimension is
// <= 8) at the update's shapes; op 0: A·Bᵀ (forward), 1: Aᵀ·B (weight gradients), 2: A·B (input
// gradients). Counters: gflops, and share_of_peak (of the best ISA's one-thread FMA peak,
// bench/fma_peak.h). docs/performance.md compares these with other libraries.
void BM_Gemm(benchmark::State& state) {
  const int m = static_cast<int>(state.range(0)), n = static_cast<int>(state.range(1)),
            k = static_cast<int>(state.range(2)), op = static_cast<int>(state.range(3));
  const kernels::Op op_a = op == 1 ? kernels::Op::kTranspose : kernels::Op::kNone;
  const kernels::Op op_b = op == 0 ? kernels::Op::kTranspose : kernels::Op::kNone;
  const auto a = Random(int64_t{m} * k, 1), b = Random(int64_t{k} * n, 2);
  std::vector<float> c(size_t(m) * size_t(n));
  const int lda = op_a == kernels::Op::kNone ? k : m, ldb = op_b == kernels::Op::kNone ? n : k;
  for (auto _ : state) {
    kernels::Gemm(op_a, op_b, m, n, k, a.data(), lda, b.data(), ldb, c.data(), n);
    benchmark::DoNotOptimize(c.data());
  }
  const double flops = 2.0 * m * n * k * static_cast<double>(state.iterations());
  state.counters["gflops"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsRate);
  core::ThreadPool one(1);
  const std::vector<bench::FmaPeak>& peaks = bench::MeasureFmaPeaks(one);
  if (!peaks.empty()) {
    state.counters["share_of_peak"] =
        benchmark::Counter(flops * 1e-9 / peaks.back().gflops, benchmark::Counter::kIsRate);
  }
}
BENCHMARK(BM_Gemm)
    ->ArgNames({"m", "n", "k", "op"})
    ->Args({512, 256, 256, 0})
    ->Args({256, 256, 512, 0})
    ->Args({256, 512, 256, 0})
    ->Args({256, 512, 256, 1})
    ->Args({512, 256, 256, 2})
    ->Args({256, 2560, 14, 0})
    ->Args({100, 64, 128, 0})
    ->Args({64, 128, 100, 1})
    ->Args({100, 128, 64, 2})
    ->Args({100, 1, 128, 0})
    ->Args({100, 2, 128, 0})
    ->Args({100, 64, 4, 0})
    ->MinTime(0.2);

}  // namespace
}  // namespace pbac
