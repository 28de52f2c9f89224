#include "agents/train/trainer.h"

#include <cmath>
#include <numeric>

#include "agents/replay_buffer.h"
#include "core/config.h"
#include "core/error.h"
#include "vecenv/vec_env.h"

namespace pbac::train {

void TrainerConfig::Validate() const {
  using core::RequireConfig;
  RequireConfig(total_timesteps >= 1, "training.max_steps", total_timesteps, "an integer >= 1");
  RequireConfig(warmup_steps >= 0 && warmup_steps <= total_timesteps, "training.warmup_steps",
                warmup_steps, "an integer in [0, training.max_steps]");
  RequireConfig(num_envs >= 1, "env.num_envs", num_envs, "an integer >= 1");
  RequireConfig(updates_per_step > 0 && std::isfinite(updates_per_step),
                "training.updates_per_step", updates_per_step, "a finite value > 0");
  RequireConfig(eval_frequency >= 1, "training.eval_frequency", eval_frequency,
                "an integer >= 1");
  RequireConfig(eval_episodes >= 1, "training.eval_episodes", eval_episodes, "an integer >= 1");
  RequireConfig(buffer_size >= 1, "training.buffer_size", buffer_size, "an integer >= 1");
}

double EvalRecord::mean_return() const {
  return returns.empty() ? 0.0
                         : std::accumulate(returns.begin(), returns.end(), 0.0) /
                               static_cast<double>(returns.size());
}

struct Trainer::State {
  State(std::shared_ptr<const vecenv::Task> task, const TrainerConfig& c,
        const agents::PbacConfig& p)
      : config((c.Validate(), c)),
        spec(task->spec()),
        envs(task, {.num_envs = c.num_envs, .seed = c.seed}),
        eval_envs(task, {.num_envs = c.eval_episodes,
                         .seed = c.seed,
                         .reset_stream = core::StreamPurpose::kEvalEnvReset}),
        buffers(envs),
        eval_buffers(eval_envs),
        replay({.capacity = c.buffer_size, .obs_dim = spec.obs_dim, .act_dim = spec.act_dim}),
        batch(p.batch_size, spec.obs_dim, spec.act_dim),
        sample_rng(c.seed, core::StreamPurpose::kReplaySample, 0),
        agent(p, spec.obs_dim, spec.act_dim, c.num_envs, c.eval_episodes, c.seed) {
    for (int i = 0; i < c.num_envs; ++i) {
      warmup_rng.emplace_back(c.seed, core::StreamPurpose::kWarmupActions, i);
    }
  }

  TrainerConfig config;
  vecenv::TaskSpec spec;
  vecenv::VecEnv envs, eval_envs;
  vecenv::StepBuffers buffers, eval_buffers;
  agents::ReplayBuffer replay;
  agents::SampledBatch batch;
  core::RngStream sample_rng;
  std::vector<core::RngStream> warmup_rng;
  agents::Pbac agent;
};

Trainer::Trainer(std::shared_ptr<const vecenv::Task> task, const TrainerConfig& config,
                 const agents::PbacConfig& pbac_config)
    : state_(std::make_unique<State>(std::move(task), config, pbac_config)) {}

Trainer::~Trainer() = default;

agents::Pbac& Trainer::agent() { return state_->agent; }

EvalRecord Trainer::Evaluate(core::ThreadPool& pool, int64_t global_step) {
  State& s = *state_;
  const int n = s.config.eval_episodes, act_dim = s.spec.act_dim;
  EvalRecord record{global_step, std::vector<double>(n, 0.0), std::vector<int64_t>(n, 0)};
  std::vector<uint8_t> done(n, 0);
  std::vector<float> actions(static_cast<size_t>(n) * act_dim);
  s.eval_envs.Reset(pool, s.eval_buffers.obs_view());
  int remaining = n;
  while (remaining > 0) {
    s.agent.ActEval(pool, s.eval_buffers.obs_view(), {actions.data(), n, act_dim});
    s.eval_envs.Step(pool, {actions.data(), n, act_dim}, s.eval_buffers.view());
    for (int i = 0; i < n; ++i) {
      if (done[i]) continue;
      record.returns[i] += s.eval_buffers.reward[i];
      ++record.lengths[i];
      if (s.eval_buffers.terminated[i] || s.eval_buffers.truncated[i]) {
        done[i] = 1;
        --remaining;
      }
    }
  }
  return record;
}

TrainResult Trainer::Run(core::ThreadPool& pool, TrainSink* sink, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  State& s = *state_;
  TrainSink null_sink;
  if (sink == nullptr) sink = &null_sink;
  const TrainerConfig& c = s.config;
  const int n = c.num_envs, obs_dim = s.spec.obs_dim, act_dim = s.spec.act_dim;
  std::vector<float> actions(static_cast<size_t>(n) * act_dim);
  std::vector<float> obs_before(static_cast<size_t>(n) * obs_dim);
  std::vector<uint8_t> episode_start(n, 1), keep(n, 1);
  std::vector<double> episode_return(n, 0.0);
  std::vector<int64_t> episode_length(n, 0);
  TrainResult result;

  PhaseTimer::Switch(timer, kTrainPhaseEnv);
  s.envs.Reset(pool, s.buffers.obs_view());
  auto evaluate = [&](int64_t step) {
    PhaseTimer::Switch(timer, kTrainPhaseEval);
    result.evals.push_back(Evaluate(pool, step));
    PhaseTimer::Switch(timer, kTrainPhaseLogging);
    sink->OnEval(result.evals.back());
  };
  evaluate(0);
  int64_t step = 0;
  double update_credit = 0.0;
  while (step < c.total_timesteps) {
    PhaseTimer::Switch(timer, kTrainPhaseAct);
    if (step < c.warmup_steps) {
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < act_dim; ++j) {
          actions[size_t(i) * act_dim + j] = static_cast<float>(s.warmup_rng[i].Uniform(-1, 1));
        }
      }
    } else {
      s.agent.Act(pool, s.buffers.obs_view(), episode_start, {actions.data(), n, act_dim});
    }
    PhaseTimer::Switch(timer, kTrainPhaseBuffer);
    obs_before = s.buffers.obs;
    PhaseTimer::Switch(timer, kTrainPhaseEnv);
    s.envs.Step(pool, {actions.data(), n, act_dim}, s.buffers.view());
    PhaseTimer::Switch(timer, kTrainPhaseBuffer);
    for (int i = 0; i < n; ++i) keep[i] = !s.buffers.physics_reset[i];
    s.replay.Add({obs_before.data(), n, obs_dim}, {actions.data(), n, act_dim},
                 s.buffers.reward, {s.buffers.final_obs.data(), n, obs_dim},
                 s.buffers.terminated, s.buffers.truncated, keep);
    PhaseTimer::Switch(timer, kTrainPhaseLogging);
    const int64_t step_before = step;
    step += n;
    for (int i = 0; i < n; ++i) {
      episode_return[i] += s.buffers.reward[i];
      ++episode_length[i];
      episode_start[i] = s.buffers.terminated[i] || s.buffers.truncated[i];
      if (episode_start[i]) {
        sink->OnEpisode({step, i, episode_return[i], episode_length[i],
                         s.buffers.physics_reset[i] != 0});
        ++result.episodes;
        episode_return[i] = 0.0;
        episode_length[i] = 0;
      }
    }
    if (step > c.warmup_steps) {
      update_credit += c.updates_per_step * static_cast<double>(step - std::max(step_before, c.warmup_steps));
      while (update_credit >= 1.0 && s.replay.size() > 0) {
        PhaseTimer::Switch(timer, kTrainPhaseBuffer);
        s.replay.Sample(pool, s.batch.batch_size, s.sample_rng, s.batch);
        PhaseTimer::Switch(timer, kTrainPhaseUpdate);
        const agents::PbacUpdateMetrics m = s.agent.Update(pool, s.batch);
        PhaseTimer::Switch(timer, kTrainPhaseLogging);
        sink->OnUpdate(step, s.agent.num_updates(), m);
        update_credit -= 1.0;
      }
    }
    if (step / c.eval_frequency != step_before / c.eval_frequency && step < c.total_timesteps) {
      evaluate(step);
    }
  }
  evaluate(step);
  PhaseTimer::Stop(timer);
  result.env_steps = step;
  result.updates = s.agent.num_updates();
  result.physics_resets = s.envs.TotalCounters().physics_resets;
  return result;
}

}  // namespace pbac::train
