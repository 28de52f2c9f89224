// Ensemble critic forward+backward against the GEMM-only floor, side by side in one run.
//
// BM_CriticFwdBwd/in_dim/num_critics/batch_size/threads: one critic update's network work
// (Forward with cache + Backward to parameter gradients, shared input, crelu + LayerNorm,
// 3 x 256) and, interleaved (alternating which goes first), exactly the same GEMMs alone through
// Eigen on the same shapes, split over members on the same pool: forward A·Wᵀ per layer,
// backward dZᵀ·A and dZ·W per layer (no input gradient). Counters:
//   gflops            our fused pass, counting the GEMM flops only
//   floor_gflops      the bare GEMMs
//   ratio_to_floor    our time / floor time (target <= 1.10 at K = 10, B = 256, 2 threads)
// Hopper, Ant and Humanoid critic inputs are obs + act = 14, 113 (105 + 8), 365 (348 + 17).
// Compiled with -mavx2 -mfma like the kernels (Eigen must see one ISA per binary).
#include <chrono>
#include <vector>

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ensemble_mlp.h"

namespace pbac {
namespace {

using Clock = std::chrono::steady_clock;
using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::vector<float> Random(int64_t n, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 0);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.Uniform(-0.1, 0.1));
  return v;
}

// The floor: per member, the GEMMs of one forward + backward with nothing else.
struct GemmFloor {
  GemmFloor(const kernels::EnsembleMlpShape& s, int batch_size) : shape(s) {
    for (int l = 0; l < s.num_layers; ++l) {
      for (int k = 0; k < s.num_members; ++k) {
        weights.emplace_back(RowMatrix::Random(s.LayerOutDim(l), s.LayerInDim(l)));
        grads.emplace_back(s.LayerOutDim(l), s.LayerInDim(l));
        inputs.emplace_back(RowMatrix::Random(batch_size, s.LayerInDim(l)));
        outputs.emplace_back(batch_size, s.LayerOutDim(l));
        input_grads.emplace_back(batch_size, s.LayerInDim(l));
      }
    }
  }
  void Run(core::ThreadPool& pool) {
    const int K = shape.num_members;
    pool.ParallelFor(K, 1, [&](int64_t begin, int64_t end) {
      for (int64_t k = begin; k < end; ++k) {
        for (int l = 0; l < shape.num_layers; ++l) {
          const size_t i = l * K + k;
          outputs[i].noalias() = inputs[i] * weights[i].transpose();
        }
        for (int l = shape.num_layers - 1; l >= 0; --l) {
          const size_t i = l * K + k;
          grads[i].noalias() = outputs[i].transpose() * inputs[i];
          if (l > 0) input_grads[i].noalias() = outputs[i] * weights[i];
        }
      }
    });
  }
  kernels::EnsembleMlpShape shape;
  std::vector<RowMatrix> weights, grads, inputs, outputs, input_grads;
};

void BM_CriticFwdBwd(benchmark::State& state) {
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
  GemmFloor floor(shape, batch);

  auto run_ours = [&] {
    const auto t0 = Clock::now();
    critic.Forward(params.data(), kernels::SharedInput(x.data(), batch), q.data(), &ws, pool);
    critic.Backward(params.data(), kernels::SharedInput(x.data(), batch), ws, d_q.data(),
                    grads.data(), {}, nullptr, pool);
    return std::chrono::duration<double>(Clock::now() - t0).count();
  };
  auto run_floor = [&] {
    const auto t0 = Clock::now();
    floor.Run(pool);
    return std::chrono::duration<double>(Clock::now() - t0).count();
  };
  run_ours();  // warm-up: first touch of the workspace pages
  run_floor();
  double ours = 0, bare = 0;
  int64_t iterations = 0;
  for (auto _ : state) {
    double t_ours, t_floor;
    if (iterations % 2 == 0) {
      t_ours = run_ours();
      t_floor = run_floor();
    } else {
      t_floor = run_floor();
      t_ours = run_ours();
    }
    benchmark::DoNotOptimize(grads.data());
    ours += t_ours;
    bare += t_floor;
    state.SetIterationTime(t_ours);
    ++iterations;
  }
  // GEMM flops: forward 1x, backward 2x (dW for every layer, dA for all but the first).
  const double fwd = shape.ForwardFlops(batch);
  const double first_layer = 2.0 * batch * num_critics * in_dim * shape.hidden_dim;
  const double flops = 3.0 * fwd - first_layer;
  state.counters["gflops"] = flops * static_cast<double>(iterations) / ours * 1e-9;
  state.counters["floor_gflops"] = flops * static_cast<double>(iterations) / bare * 1e-9;
  state.counters["ratio_to_floor"] = ours / bare;
}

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

}  // namespace
}  // namespace pbac
