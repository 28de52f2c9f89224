// VecEnv throughput against the raw physics loop the task needs, side by side in one run.
//
// BM_VecEnvStep/<task>/num_envs/threads: each iteration times one VecEnv::Step of every env and,
// interleaved (alternating which goes first), the bare physics of the same env step
// (bench::RawPhysicsLoop: the same states, the same actions and ctrl mapping, mj_step x
// frame_skip plus the task's PostStep call, the same pool and chunking). Counters:
//   env_steps_per_s   VecEnv env steps per second
//   raw_steps_per_s   raw-loop env steps per second
//   ratio_to_raw      median raw time / median VecEnv time per iteration (1.0 = no engine
//                     overhead; target >= 0.95)
// The reported time is the VecEnv's (manual timing); the raw loop following resets is untimed.
// The 2-thread speedup is env_steps_per_s at threads:2 over threads:1, same num_envs.
#include <algorithm>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "bench/raw_physics.h"
#include "bench/side_by_side.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "vecenv/registry.h"
#include "vecenv/vec_env.h"

namespace pbac {
namespace {

constexpr int kActionTableSteps = 64;

void BM_VecEnvStep(benchmark::State& state, const char* task_id) {
  const int num_envs = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  auto task = vecenv::MakeTask(task_id);
  const int act_dim = task->spec().act_dim;
  core::ThreadPool pool(threads);
  vecenv::VecEnv envs(task, {.num_envs = num_envs, .seed = 1});
  vecenv::StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  bench::RawPhysicsLoop raw(envs);

  std::vector<float> actions(static_cast<size_t>(kActionTableSteps) * num_envs * act_dim);
  core::RngStream rng(1, core::StreamPurpose::kTest, 0);
  for (float& a : actions) a = static_cast<float>(rng.Uniform(-1, 1));

  bench::SideBySide timing;
  int64_t iteration = 0;
  for (auto _ : state) {
    const float* a = &actions[(iteration % kActionTableSteps) * num_envs * act_dim];
    auto run_raw = [&] { raw.Step(pool, a); };
    auto run_vec = [&] { envs.Step(pool, {a, num_envs, act_dim}, buf.view()); };
    state.SetIterationTime(timing.Time(run_vec, run_raw));
    benchmark::ClobberMemory();
    raw.FollowEpisodeEnds(buf.view());
    ++iteration;
  }
  const double steps = static_cast<double>(iteration) * num_envs;
  state.SetItemsProcessed(static_cast<int64_t>(steps));
  state.counters["env_steps_per_s"] = steps / timing.OursTotal();
  state.counters["raw_steps_per_s"] = steps / timing.BaselineTotal();
  state.counters["ratio_to_raw"] = timing.BaselineMedian() / timing.OursMedian();
  state.counters["physics_resets"] = static_cast<double>(envs.TotalCounters().physics_resets);
  state.SetLabel(std::string(task_id));
}

void VecEnvArgs(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    for (int num_envs : {1, 16, 64}) b->Args({num_envs, threads});
  }
  b->ArgNames({"num_envs", "threads"})->UseManualTime()->MinTime(1.0)->Unit(benchmark::kMicrosecond);
}

// BM_VecEnvThreadSpeedup/<task>/num_envs: the same VecEnv step on a 1-thread and a 2-thread
// pool, alternating within each iteration, so that slow drifts of a shared machine hit both.
// Counter speedup_2_threads = 1-thread time / 2-thread time (target >= 1.8 at 64 envs).
void BM_VecEnvThreadSpeedup(benchmark::State& state, const char* task_id) {
  const int num_envs = static_cast<int>(state.range(0));
  auto task = vecenv::MakeTask(task_id);
  const int act_dim = task->spec().act_dim;
  core::ThreadPool one(1), two(2);
  vecenv::VecEnv envs_one(task, {.num_envs = num_envs, .seed = 1});
  vecenv::VecEnv envs_two(task, {.num_envs = num_envs, .seed = 1});
  vecenv::StepBuffers buf_one(envs_one), buf_two(envs_two);
  envs_one.Reset(one, buf_one.obs_view());
  envs_two.Reset(two, buf_two.obs_view());
  std::vector<float> actions(static_cast<size_t>(kActionTableSteps) * num_envs * act_dim);
  core::RngStream rng(1, core::StreamPurpose::kTest, 0);
  for (float& a : actions) a = static_cast<float>(rng.Uniform(-1, 1));
  bench::SideBySide timing;
  int64_t iteration = 0;
  for (auto _ : state) {
    const float* a = &actions[(iteration % kActionTableSteps) * num_envs * act_dim];
    state.SetIterationTime(
        timing.Time([&] { envs_two.Step(two, {a, num_envs, act_dim}, buf_two.view()); },
                    [&] { envs_one.Step(one, {a, num_envs, act_dim}, buf_one.view()); }));
    ++iteration;
  }
  const double steps = static_cast<double>(iteration) * num_envs;
  state.counters["env_steps_per_s_1_thread"] = steps / timing.BaselineTotal();
  state.counters["env_steps_per_s_2_threads"] = steps / timing.OursTotal();
  state.counters["speedup_2_threads"] = timing.BaselineMedian() / timing.OursMedian();
}

BENCHMARK_CAPTURE(BM_VecEnvStep, hopper, "hopper")->Apply(VecEnvArgs);
BENCHMARK_CAPTURE(BM_VecEnvThreadSpeedup, hopper, "hopper")
    ->ArgName("num_envs")
    ->Arg(16)
    ->Arg(64)
    ->UseManualTime()
    ->MinTime(3.0)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_VecEnvStep, cartpole, "cartpole-swingup")->Apply(VecEnvArgs);
// Every other registered MuJoCo task at 16 envs (its ratio to the raw loop it needs), from the
// task registry: a new task is benchmarked without an edit here. Variants of one model (e.g.
// hopper-sparse) are listed too, since a reward of their own may cost time of its own.
void TaskArgs(benchmark::internal::Benchmark* b) {
  b->Args({16, 1})->Args({16, 2})->ArgNames({"num_envs", "threads"})->UseManualTime();
  b->MinTime(1.0)->Unit(benchmark::kMicrosecond);
}
const bool kEveryTaskRegistered = [] {
  for (const std::string& id : vecenv::TaskIds()) {
    if (id == "hopper" || id == "cartpole-swingup") continue;  // above, with more shapes
    if (!bench::RawPhysicsLoop::Supported(*vecenv::MakeTask(id))) continue;  // no MuJoCo model
    benchmark::RegisterBenchmark(("BM_VecEnvStep/" + id).c_str(),
                                 [id](benchmark::State& state) { BM_VecEnvStep(state, id.c_str()); })
        ->Apply(TaskArgs);
  }
  return true;
}();

}  // namespace
}  // namespace pbac
