#include "bench/measure_env.h"

#include <memory>
#include <optional>
#include <vector>

#include "provenance/provenance.h"
#include "bench/raw_physics.h"
#include "bench/side_by_side.h"
#include "core/config.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "vecenv/registry.h"
#include "vecenv/vec_env.h"

namespace pbac::bench {
namespace {

constexpr int kActionTableSteps = 64;

}  // namespace

nlohmann::json MeasureEnv(const EnvRequest& r, const MeasureOptions& options) {
  options.Validate();
  core::RequireConfig(r.num_envs >= 1, "--num-envs", r.num_envs, "an integer >= 1");
  core::ThreadPool::RequireValidThreadCount("--threads", r.threads);
  const auto task = vecenv::MakeTask(r.env);
  const int n = r.num_envs, act_dim = task->spec().act_dim;
  core::ThreadPool pool(r.threads);
  vecenv::VecEnv envs(task, {.num_envs = n, .seed = 1});
  vecenv::StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  std::optional<RawPhysicsLoop> raw;
  if (RawPhysicsLoop::Supported(*task)) raw.emplace(envs);

  std::vector<float> actions(static_cast<size_t>(kActionTableSteps) * n * act_dim);
  core::RngStream rng(1, core::StreamPurpose::kTest, 0);
  for (float& a : actions) a = static_cast<float>(rng.Uniform(-1, 1));
  int64_t iteration = 0;
  // One iteration: the VecEnv step and, alternating which goes first, the raw loop on the same
  // states (following the VecEnv's resets is untimed). Without a raw loop the baseline does
  // nothing.
  auto iterate = [&](SideBySide& timing) {
    const float* a = &actions[static_cast<size_t>(iteration % kActionTableSteps) * n * act_dim];
    timing.Time([&] { envs.Step(pool, {a, n, act_dim}, buf.view()); },
                [&] {
                  if (raw) raw->Step(pool, a);
                });
    if (raw) raw->FollowEpisodeEnds(buf.view());
    ++iteration;
  };
  {
    SideBySide warmup;
    RunFor(options.warmup_s, 1, [&] { iterate(warmup); });
  }
  std::vector<double> rate, raw_rate, ratio, ms_vec, ms_raw;
  int64_t iterations = 0;
  for (int rep = 0; rep < options.repetitions; ++rep) {
    SideBySide timing;
    iterations += RunFor(options.min_time_s, 3, [&] { iterate(timing); });
    rate.push_back(n / timing.OursMedian());
    ms_vec.push_back(timing.OursMedian() * 1e3);
    if (raw) {
      raw_rate.push_back(n / timing.BaselineMedian());
      ratio.push_back(timing.BaselineMedian() / timing.OursMedian());
      ms_raw.push_back(timing.BaselineMedian() * 1e3);
    }
  }
  nlohmann::json point = {{"bench", "env"},
                          {"env", r.env},
                          {"obs_dim", task->spec().obs_dim},
                          {"act_dim", act_dim},
                          {"agent", nullptr},
                          {"num_critics", nullptr},
                          {"batch_size", nullptr},
                          {"width", nullptr},
                          {"num_envs", n},
                          {"threads", r.threads},
                          {"updates_per_step", nullptr},
                          {"repetitions", options.repetitions},
                          {"iterations", iterations},
                          {"env_steps_per_s", ToJson(Summarize(rate))}};
  nlohmann::json phases = {{"vecenv_step", Median(ms_vec)}};
  if (raw) {
    point["raw_steps_per_s"] = ToJson(Summarize(raw_rate));
    point["ratio_to_raw"] = ToJson(Summarize(ratio));
    phases["raw_step"] = Median(ms_raw);
  } else {
    point["raw_steps_per_s"] = nullptr;
    point["ratio_to_raw"] = nullptr;
    point["ratio_to_raw_note"] =
        r.env + " is analytic (no MuJoCo model): there is no raw mj_step loop to compare with";
  }
  point["physics_resets"] = envs.TotalCounters().physics_resets;
  point["phases"] = phases;
  point["machine"] = provenance::Collect(r.threads);
  return point;
}

}  // namespace pbac::bench
