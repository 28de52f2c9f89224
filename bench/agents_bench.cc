// The full PBAC update against its GEMM-only floor, side by side in one run.
//
// BM_PbacUpdate/obs_dim/act_dim/threads: Pbac::Update at the paper settings (K = 10 critics and
// heads, batch 256, crelu + LayerNorm 3 x 256): target action and target critics, critic
// forward, PAC-Bayes loss with drawn masks, critic backward and Adam, actor through the updated
// critics (dQ/da only), actor backward and Adam, α, Polyak. Interleaved with it, exactly the
// GEMMs of one such step through kernels::Gemm (bench::UpdateFloor of Pbac::UpdateGemms, performance.md §5.3, minimal
// variant): actor fwd (s'), K target-critic fwd, K critic fwd, K critic bwd, actor fwd (s),
// K critic fwd, K critic bwd to the action, actor bwd. Counters: updates_per_s, floor_updates_per_s, ratio_to_floor
// (target <= 1.10), the GEMM rate of each, ms_<phase>: milliseconds per update in each phase
// of agents/update_phases.h, and floor_ms_<phase>: the floor's GEMMs of that phase. Hopper (11, 3), Ant (105, 8), Humanoid (348, 17).
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "agents/pbac.h"
#include "agents/replay_buffer.h"
#include "bench/update_floor.h"
#include "bench/side_by_side.h"
#include "core/parallel.h"

namespace pbac {
namespace {

void BM_PbacUpdate(benchmark::State& state) {
  const int obs_dim = static_cast<int>(state.range(0));
  const int act_dim = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  core::ThreadPool pool(threads);
  const agents::PbacConfig config;  // the paper settings
  const int B = agents::AgentDims{}.batch_size;  // the paper's 256
  agents::Pbac agent(config, {.obs_dim = obs_dim, .act_dim = act_dim, .batch_size = B});
  agents::SampledBatch batch(B, obs_dim, act_dim);
  bench::FillRandomBatch(batch);

  bench::UpdateFloor update_floor(agent.UpdateGemms());
  core::PhaseTimer floor_phases(agents::kUpdatePhaseNames);
  auto run_floor = [&] { update_floor.Run(pool, &floor_phases); };
  core::PhaseTimer phases(agents::kUpdatePhaseNames);
  auto run_update = [&] { benchmark::DoNotOptimize(agent.Update(pool, batch, &phases)); };
  run_update();  // warm-up
  run_floor();
  phases.Reset();
  floor_phases.Reset();
  bench::SideBySide timing;
  for (auto _ : state) state.SetIterationTime(timing.Time(run_update, run_floor));
  const double flops = update_floor.Flops();
  const double n = static_cast<double>(timing.iterations());
  const double ours = timing.OursTotal(), floor = timing.BaselineTotal();
  state.counters["updates_per_s"] = n / ours;
  state.counters["floor_updates_per_s"] = n / floor;
  state.counters["ratio_to_floor"] = timing.OursMedian() / timing.BaselineMedian();
  state.counters["gflops"] = flops * n / ours * 1e-9;
  for (int p = 0; p < phases.num_phases(); ++p) {
    const std::string name(phases.name(p));
    state.counters["ms_" + name] = phases.seconds(p) / n * 1e3;
    if (floor_phases.count(p) > 0) {
      state.counters["floor_ms_" + name] = floor_phases.seconds(p) / n * 1e3;
    }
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
