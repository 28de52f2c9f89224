// The full PBAC update against its GEMM-only floor, side by side in one run.
//
// BM_PbacUpdate/obs_dim/act_dim/threads: Pbac::Update at the paper settings (K = 10 critics and
// heads, batch 256, crelu + LayerNorm 3 x 256): target action and target critics, critic
// forward, PAC-Bayes loss with drawn masks, critic backward and Adam, actor through the updated
// critics (dQ/da only), actor backward and Adam, α, Polyak. Interleaved with it, exactly the
// GEMMs of one such step through Eigen (performance.md §5.3, minimal variant): actor fwd (s'),
// K target-critic fwd, K critic fwd, K critic bwd, actor fwd (s), K critic fwd, K critic bwd to
// the action, actor bwd. Counters: updates_per_s, floor_updates_per_s, ratio_to_floor
// (target <= 1.10), the GEMM rate of each, and ms_<phase>: milliseconds per update in each
// phase of agents/update_phases.h. Hopper (11, 3), Ant (105, 8), Humanoid (348, 17).
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "agents/pbac.h"
#include "agents/replay_buffer.h"
#include "bench/gemm_floor.h"
#include "bench/side_by_side.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace pbac {
namespace {

void FillBatch(agents::SampledBatch& batch, core::RngStream& rng) {
  for (float& v : batch.obs) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.next_obs) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.action) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.reward) v = static_cast<float>(rng.Uniform(-1, 1));
  for (auto& d : batch.terminated) d = rng.Bernoulli(0.02);
}

void BM_PbacUpdate(benchmark::State& state) {
  const int obs_dim = static_cast<int>(state.range(0));
  const int act_dim = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  core::ThreadPool pool(threads);
  const agents::PbacConfig config;  // the paper settings
  const int K = config.num_critics, B = config.batch_size;
  agents::Pbac agent(config, obs_dim, act_dim, /*num_envs=*/1, /*max_eval_batch=*/1, 1);
  agents::SampledBatch batch(B, obs_dim, act_dim);
  core::RngStream rng(1, core::StreamPurpose::kTest, 0);
  FillBatch(batch, rng);

  const auto critic_shape = config.critic_network.Shape(K, obs_dim + act_dim, 1);
  const auto actor_shape = config.actor_network.Shape(1, obs_dim, K * 2 * act_dim);
  bench::GemmFloor critic_floor(critic_shape, B), actor_floor(actor_shape, B);
  auto run_floor = [&] {
    actor_floor.Forward(pool);        // a' at s'
    critic_floor.Forward(pool);       // target critics
    critic_floor.Forward(pool);       // online critics
    critic_floor.BackwardParams(pool);
    actor_floor.Forward(pool);        // ã at s
    critic_floor.Forward(pool);       // Q_k(s, ã_k)
    critic_floor.BackwardToInput(pool, act_dim);
    actor_floor.BackwardParams(pool);
  };
  core::PhaseTimer phases(agents::kUpdatePhaseNames);
  auto run_update = [&] { benchmark::DoNotOptimize(agent.Update(pool, batch, &phases)); };
  run_update();  // warm-up
  run_floor();
  phases.Reset();
  bench::SideBySide timing;
  for (auto _ : state) state.SetIterationTime(timing.Time(run_update, run_floor));
  const double flops = 2 * actor_floor.ForwardFlops() + actor_floor.BackwardParamsFlops() +
                       3 * critic_floor.ForwardFlops() + critic_floor.BackwardParamsFlops() +
                       critic_floor.BackwardToInputFlops(act_dim);
  const double n = static_cast<double>(timing.iterations());
  const double ours = timing.OursTotal(), floor = timing.BaselineTotal();
  state.counters["updates_per_s"] = n / ours;
  state.counters["floor_updates_per_s"] = n / floor;
  state.counters["ratio_to_floor"] = timing.OursMedian() / timing.BaselineMedian();
  state.counters["gflops"] = flops * n / ours * 1e-9;
  for (int p = 0; p < phases.num_phases(); ++p) {
    state.counters["ms_" + std::string(phases.name(p))] = phases.seconds(p) / n * 1e3;
  }
  state.counters["floor_gflops"] = flops * n / floor * 1e-9;
}

BENCHMARK(BM_PbacUpdate)
    ->ArgNames({"obs_dim", "act_dim", "threads"})
    ->Args({11, 3, 2})
    ->Args({105, 8, 2})
    ->Args({348, 17, 2})
    ->Args({11, 3, 1})
    ->UseManualTime()
    ->MinTime(2.0)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace pbac
