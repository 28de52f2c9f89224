#include "apps/pbac-bench/measure_train.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "provenance/provenance.h"
#include "agents/train/trainer.h"
#include "bench/side_by_side.h"
#include "core/config.h"
#include "core/parallel.h"
#include "core/phase_timer.h"
#include "vecenv/registry.h"

namespace pbac::bench {
namespace {

train::TrainerConfig TrainerConfigFor(const TrainRequest& r, int64_t steps, int batch_size) {
  train::TrainerConfig c;
  c.batch_size = batch_size;
  c.total_timesteps = steps;
  c.warmup_steps = std::min(r.warmup_steps, steps);
  c.num_envs = r.num_envs;
  c.updates_per_step = r.updates_per_step;
  c.eval_frequency = r.eval_frequency > 0 ? r.eval_frequency : steps;
  c.eval_episodes = r.eval_episodes;
  c.buffer_size = std::max<int64_t>(steps, batch_size);
  c.seed = r.seed;
  c.diagnostics = r.diagnostics;
  return c;
}


}  // namespace

void ValidateTrainRequest(const TrainRequest& r) {
  using core::RequireConfig;
  (void)MakeBenchAgent(r.shape);
  RequireConfig(r.num_envs >= 1, "--num-envs", r.num_envs, "an integer >= 1");
  RequireConfig(r.updates_per_step > 0 && std::isfinite(r.updates_per_step),
                "--updates-per-step", r.updates_per_step, "a finite value > 0");
  RequireConfig(r.steps >= 1, "--steps", r.steps, "an integer >= 1");
  RequireConfig(r.warmup_steps >= 0 && r.warmup_steps <= r.steps, "--warmup-steps",
                r.warmup_steps, "an integer in [0, --steps]");
  RequireConfig(r.eval_episodes >= 1, "--eval-episodes", r.eval_episodes, "an integer >= 1");
  RequireConfig(r.eval_frequency >= 0, "--eval-frequency", r.eval_frequency,
                "an integer >= 0 (0: at the start and the end)");
  core::ThreadPool::RequireValidThreadCount("--threads", r.threads);
  (void)vecenv::MakeTask(r.env);
}

nlohmann::json MeasureTrain(const TrainRequest& r, const MeasureOptions& options) {
  options.Validate();
  ValidateTrainRequest(r);
  const auto task = vecenv::MakeTask(r.env);
  const BenchAgent agent = MakeBenchAgent(r.shape);
  core::ThreadPool pool(r.threads);
  if (options.warmup_s > 0) {
    const int64_t steps = std::min(r.steps, r.warmup_steps + 16 * int64_t{r.num_envs});
    train::Trainer warmup(task, TrainerConfigFor(r, steps, agent.batch_size), *agent.config);
    warmup.Run(pool);
  }
  core::PhaseTimer timer(train::kTrainPhaseNames);
  const int num_phases = timer.num_phases();
  std::vector<double> rate, update_rate, wall;
  std::vector<std::vector<double>> ms(num_phases), share(num_phases);
  int64_t updates = 0, physics_resets = 0;
  for (int rep = 0; rep < options.repetitions; ++rep) {
    train::Trainer trainer(task, TrainerConfigFor(r, r.steps, agent.batch_size), *agent.config);
    timer.Reset();
    train::TrainResult result;
    const double seconds = Seconds([&] { result = trainer.Run(pool, nullptr, &timer); });
    rate.push_back(static_cast<double>(result.env_steps) / seconds);
    update_rate.push_back(static_cast<double>(result.updates) / seconds);
    wall.push_back(seconds);
    updates = result.updates;
    physics_resets += result.physics_resets;
    for (int p = 0; p < num_phases; ++p) {
      ms[p].push_back(timer.seconds(p) * 1e3);
      share[p].push_back(timer.seconds(p) / seconds);
    }
  }
  nlohmann::json phases = nlohmann::json::object(), shares = nlohmann::json::object();
  for (int p = 0; p < num_phases; ++p) {
    phases[std::string(timer.name(p))] = Median(ms[p]);
    shares[std::string(timer.name(p))] = Median(share[p]);
  }
  return {{"bench", "train"},
          {"env", r.env},
          {"obs_dim", task->spec().obs_dim},
          {"act_dim", task->spec().act_dim},
          {"agent", r.shape.agent},
          {"num_critics", agent.num_critics > 0 ? nlohmann::json(agent.num_critics) : nullptr},
          {"batch_size", agent.batch_size},
          {"width", agent.width > 0 ? nlohmann::json(agent.width) : nullptr},
          {"num_envs", r.num_envs},
          {"threads", r.threads},
          {"updates_per_step", r.updates_per_step},
          {"steps", r.steps},
          {"warmup_steps", r.warmup_steps},
          {"eval_episodes", r.eval_episodes},
          {"eval_frequency", r.eval_frequency},
          {"diagnostics", r.diagnostics},
          {"repetitions", options.repetitions},
          {"updates", updates},
          {"physics_resets", physics_resets},
          {"env_steps_per_s", ToJson(Summarize(rate))},
          {"updates_per_s", ToJson(Summarize(update_rate))},
          {"wall_s", ToJson(Summarize(wall))},
          {"phases", phases},
          {"phase_share", shares},
          {"machine", provenance::Collect(r.threads)}};
}

}  // namespace pbac::bench
