#include "bench/measure_update.h"

#include <algorithm>
#include <chrono>
#include <memory>

#include "agents/registry.h"
#include "agents/replay_buffer.h"
#include "provenance/provenance.h"
#include "agents/update_phases.h"
#include "bench/bench_agent.h"
#include "bench/fma_peak.h"
#include "bench/side_by_side.h"
#include "bench/thread_model.h"
#include "bench/update_floor.h"
#include "core/config.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/phase_timer.h"
#include "core/strings.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"

namespace pbac::bench {
namespace {

// One agent update on a fixed batch, and the floor of the same shapes.
class UpdateSubject {
 public:
  UpdateSubject(const agents::AgentConfig& config, int obs_dim, int act_dim, int batch_size)
      : agent_(config.Make({.obs_dim = obs_dim, .act_dim = act_dim, .batch_size = batch_size})),
        batch_(batch_size, obs_dim, act_dim, agent_->insertion_mask_width()),
        floor_(agent_->UpdateGemms()) {
    FillRandomBatch(batch_);
  }
  void Update(core::ThreadPool& pool, core::PhaseTimer* timer) { agent_->Update(pool, batch_, timer); }
  void Floor(core::ThreadPool& pool, core::PhaseTimer* timer) { floor_.Run(pool, timer); }
  double FloorFlops() const { return floor_.Flops(); }

 private:
  std::unique_ptr<agents::Agent> agent_;
  agents::SampledBatch batch_;
  UpdateFloor floor_;
};

// Updates on a traced one-thread pool, modelled for r.model_threads.
nlohmann::json ModelUpdateThreads(const UpdateRequest& r, const BenchAgent& agent, int obs_dim,
                                  int act_dim, const MeasureOptions& options) {
  core::ThreadPool pool(1);
  const auto subject =
      std::make_unique<UpdateSubject>(*agent.config, obs_dim, act_dim, agent.batch_size);
  RunFor(options.warmup_s, 1, [&] { subject->Update(pool, nullptr); });
  core::ParallelTrace trace;
  pool.SetTrace(&trace);
  const auto start = std::chrono::steady_clock::now();
  const int64_t updates = RunFor(options.min_time_s, 3, [&] { subject->Update(pool, nullptr); });
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  pool.SetTrace(nullptr);
  return ThreadModelJson(trace, wall, updates, r.model_threads);
}

}  // namespace

void ValidateUpdateRequest(const UpdateRequest& r) {
  (void)MakeBenchAgent(r.shape);  // unknown agents name the known ones
  core::ThreadPool::RequireValidThreadCount("--threads", r.threads);
  for (int t : r.model_threads) {
    core::RequireConfig(t >= 1 && t <= 4096, "--model-threads", t, "thread counts in [1, 4096]");
  }
  (void)vecenv::MakeTask(r.env);  // unknown ids name the closest one
}

nlohmann::json MeasureUpdate(const UpdateRequest& r, const MeasureOptions& options) {
  options.Validate();
  ValidateUpdateRequest(r);
  const auto task = vecenv::MakeTask(r.env);
  const int obs_dim = task->spec().obs_dim, act_dim = task->spec().act_dim;
  core::ThreadPool pool(r.threads);
  const std::vector<FmaPeak>& peaks = MeasureFmaPeaks(pool);
  const BenchAgent agent = MakeBenchAgent(r.shape);
  const auto subject = std::make_unique<UpdateSubject>(*agent.config, obs_dim, act_dim,
                                                       agent.batch_size);
  core::PhaseTimer phases(agents::kUpdatePhaseNames), floor_phases(agents::kUpdatePhaseNames);
  auto update = [&] { subject->Update(pool, &phases); };
  auto floor = [&] { subject->Floor(pool, &floor_phases); };
  {
    SideBySide warmup;
    RunFor(options.warmup_s, 1, [&] { warmup.Time(update, floor); });
  }
  const int num_phases = phases.num_phases();
  std::vector<double> rate, floor_rate, ratio, gflops, floor_gflops;
  std::vector<std::vector<double>> ms(num_phases), floor_ms(num_phases);
  int64_t iterations = 0;
  for (int rep = 0; rep < options.repetitions; ++rep) {
    phases.Reset();
    floor_phases.Reset();
    SideBySide timing;
    const int64_t n = RunFor(options.min_time_s, 3, [&] { timing.Time(update, floor); });
    iterations += n;
    rate.push_back(1 / timing.OursMedian());
    floor_rate.push_back(1 / timing.BaselineMedian());
    ratio.push_back(timing.OursMedian() / timing.BaselineMedian());
    gflops.push_back(subject->FloorFlops() / timing.OursMedian() * 1e-9);
    floor_gflops.push_back(subject->FloorFlops() / timing.BaselineMedian() * 1e-9);
    for (int p = 0; p < num_phases; ++p) {
      ms[p].push_back(phases.seconds(p) / static_cast<double>(n) * 1e3);
      floor_ms[p].push_back(floor_phases.seconds(p) / static_cast<double>(n) * 1e3);
    }
  }
  nlohmann::json phase_json = nlohmann::json::object(), floor_json = nlohmann::json::object();
  for (int p = 0; p < num_phases; ++p) {
    const std::string name(phases.name(p));
    phase_json[name] = Median(ms[p]);
    if (floor_phases.count(p) > 0) floor_json[name] = Median(floor_ms[p]);
  }
  nlohmann::json result = {{"bench", "update"},
                           {"env", r.env},
                           {"obs_dim", obs_dim},
                           {"act_dim", act_dim},
                           {"agent", r.shape.agent},
                           {"num_critics", agent.num_critics > 0 ? nlohmann::json(agent.num_critics) : nullptr},
                           {"batch_size", agent.batch_size},
                           {"width", agent.width > 0 ? nlohmann::json(agent.width) : nullptr},
                           {"num_envs", nullptr},
                           {"threads", r.threads},
                           {"updates_per_step", nullptr},
                           {"repetitions", options.repetitions},
                           {"iterations", iterations},
                           {"updates_per_s", ToJson(Summarize(rate))},
                           {"floor_updates_per_s", ToJson(Summarize(floor_rate))},
                           {"ratio_to_floor", ToJson(Summarize(ratio))},
                           {"gflops", ToJson(Summarize(gflops))},
                           {"floor_gflops", ToJson(Summarize(floor_gflops))},
                           {"peak_gflops", FmaPeaksJson(peaks)},
                           {"share_of_peak", ShareOfPeak(Summarize(gflops), peaks)},
                           {"floor_share_of_peak", ShareOfPeak(Summarize(floor_gflops), peaks)},
                           {"phases", phase_json},
                           {"floor_phases", floor_json},
                           {"machine", provenance::Collect(r.threads)}};
  if (!r.model_threads.empty()) {
    result["thread_model"] = ModelUpdateThreads(r, agent, obs_dim, act_dim, options);
  }
  return result;
}

}  // namespace pbac::bench
