#include "agents/train/trainer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>

#include "agents/replay_buffer.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"
#include "vecenv/vec_env.h"

namespace pbac::train {

void RegisterSettings(core::Settings& s, TrainerConfig& t) {
  s.AddInt("env.num_envs", &t.num_envs, "parallel training envs").Range(1, 4096);
  s.AddInt("training.max_steps", &t.total_timesteps, "env steps (transitions) in total").Min(1);
  s.AddInt("training.warmup_steps", &t.warmup_steps,
           "uniform-random steps before learning (at most training.max_steps)")
      .Min(0);
  s.AddDouble("training.updates_per_step", &t.updates_per_step,
              "gradient updates per env step (fractional allowed)")
      .Above(0)
      .Max(1000);
  s.AddInt("training.eval_frequency", &t.eval_frequency, "env steps between evaluations").Min(1);
  s.AddInt("training.eval_episodes", &t.eval_episodes, "episodes per evaluation").Range(1, 1000);
  s.AddInt("training.batch_size", &t.batch_size, "minibatch size (at most training.buffer_size)")
      .Range(1, 65536);
  s.AddInt("training.buffer_size", &t.buffer_size, "replay capacity (transitions)").Min(1);
  s.AddInt("training.stop_when_solved", &t.stop_when_solved,
           "end the run after this many consecutive evaluations with success rate 1.0 (every "
           "episode successful at its last step; tasks with a success notion, e.g. metaworld-*); "
           "0: off")
      .Min(0);
  s.AddBool("training.diagnostics", &t.diagnostics,
            "exploration diagnostics at every evaluation: ensemble disagreement, rewarded "
            "episodes, state coverage (metrics.jsonl diagnostics/*, diagnostics.jsonl)");
}

void TrainerConfig::Validate() const {
  core::RequireRegisteredRanges(*this);
  core::RequireConfig(warmup_steps <= total_timesteps, "training.warmup_steps", warmup_steps,
                      "an integer in [0, training.max_steps]");
  core::RequireConfig(batch_size <= buffer_size, "training.batch_size", batch_size,
                      "at most training.buffer_size");
}

agents::AgentDims AgentDimsFor(const vecenv::TaskSpec& spec, const TrainerConfig& config) {
  return {.obs_dim = spec.obs_dim,
          .act_dim = spec.act_dim,
          .num_envs = config.num_envs,
          .max_eval_batch = config.eval_episodes,
          .batch_size = config.batch_size,
          .seed = config.seed};
}

namespace {

// stop_when_solved needs evaluation successes, which only tasks with has_success report.
void RequireSolvable(const vecenv::TaskSpec& spec, const TrainerConfig& c) {
  if (c.stop_when_solved > 0 && !spec.has_success) {
    core::Fail(core::ErrorKind::kUsage,
               "training.stop_when_solved = {}: task {} reports no success (only tasks with a "
               "success notion, e.g. the metaworld-* tasks, can stop when solved); expected 0",
               c.stop_when_solved, spec.id);
  }
}

}  // namespace

double EvalRecord::mean_return() const {
  return returns.empty() ? 0.0
                         : std::accumulate(returns.begin(), returns.end(), 0.0) /
                               static_cast<double>(returns.size());
}

double EvalRecord::success_rate() const {
  if (successes.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto successful = std::count(successes.begin(), successes.end(), uint8_t{1});
  return static_cast<double>(successful) / static_cast<double>(successes.size());
}

int SolvedStreak(std::span<const EvalRecord> evals) {
  int streak = 0;
  for (auto it = evals.rbegin(); it != evals.rend(); ++it) {
    if (!it->has_success() || it->success_rate() != 1.0) break;
    ++streak;
  }
  return streak;
}

// Where the loop stands between iterations: everything Run keeps besides the components.
struct LoopState {
  bool started = false;       // the training envs were reset
  bool eval_pending = true;   // an evaluation is owed (step 0, a crossed eval_frequency)
  int64_t step = 0;           // transitions collected
  double update_credit = 0;   // updates owed
  int64_t episodes = 0;
  std::vector<uint8_t> episode_start;
  std::vector<double> episode_return;
  std::vector<int64_t> episode_length;
  std::vector<EvalRecord> evals;
};

int64_t TrainerMemory::total() const { return agent + replay + envs; }

TrainerMemory EstimateTrainerMemory(const vecenv::Task& task, const TrainerConfig& config,
                                    const agents::AgentConfig& agent) {
  const vecenv::TaskSpec& spec = task.spec();
  const agents::AgentDims dims = AgentDimsFor(spec, config);
  // Per env: its instance and a row of the step buffers (obs, next obs, action, reward, flags).
  const int64_t env_bytes = task.InstanceBytes() +
      static_cast<int64_t>(sizeof(float)) * (2 * spec.obs_dim + spec.act_dim + 1) + 2;
  // A sampled batch row: obs, next obs, action, reward, flags and its index. The insertion masks
  // (SUNRISE's, a byte per member and transition) are left out: at most a few per cent.
  const int64_t batch_row = static_cast<int64_t>(sizeof(float)) * (2 * spec.obs_dim + spec.act_dim + 1) +
                            2 + static_cast<int64_t>(sizeof(int64_t));
  TrainerMemory m;
  m.agent = agent.BytesNeeded(dims);
  m.replay = agents::ReplayBuffer::BytesNeeded({.capacity = config.buffer_size,
                                                .obs_dim = spec.obs_dim,
                                                .act_dim = spec.act_dim}) +
             config.batch_size * batch_row;
  m.envs = (int64_t{config.num_envs} + config.eval_episodes) * env_bytes;
  return m;
}

void RequireTrainerMemory(const vecenv::Task& task, const TrainerConfig& config,
                          const agents::AgentConfig& agent) {
  // The replay buffer's own check first: it also catches sizes beyond any address space.
  agents::ReplayBufferConfig{.capacity = config.buffer_size,
                             .obs_dim = task.spec().obs_dim,
                             .act_dim = task.spec().act_dim}.Validate();
  const TrainerMemory m = EstimateTrainerMemory(task, config, agent);
  const agents::MachineMemoryInfo memory = agents::MachineMemory();
  if (memory.bytes <= 0 || m.total() <= memory.bytes) return;
  constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;
  const auto gib = [&](int64_t bytes) { return static_cast<double>(bytes) / kGiB; };
  core::Fail(core::ErrorKind::kUsage,
             "this run needs about {:.1f} GiB, more than the {:.1f} GiB of {} on this machine: "
             "{:.1f} GiB for the {} networks, their optimizer state and workspaces (model.num_critics, "
             "model.*_hidden_dim, model.*_num_layers, training.batch_size), {:.1f} GiB for the "
             "replay buffer (training.buffer_size), {:.1f} GiB for the envs (env.num_envs, "
             "training.eval_episodes); lower the largest",
             gib(m.total()), gib(memory.bytes), memory.source, gib(m.agent), agent.algorithm(),
             gib(m.replay), gib(m.envs));
}

struct Trainer::State {
  State(std::shared_ptr<const vecenv::Task> task, const TrainerConfig& c,
        const agents::AgentConfig& a)
      : config((c.Validate(), RequireSolvable(task->spec(), c),
                RequireTrainerMemory(*task, c, a), c)),
        spec(task->spec()),
        envs(task, {.num_envs = c.num_envs, .seed = c.seed}),
        eval_envs(task, {.num_envs = c.eval_episodes,
                         .seed = c.seed,
                         .reset_stream = core::StreamPurpose::kEvalEnvReset}),
        buffers(envs),
        eval_buffers(eval_envs),
        agent(a.Make(AgentDimsFor(spec, c))),
        replay({.capacity = c.buffer_size,
                .obs_dim = spec.obs_dim,
                .act_dim = spec.act_dim,
                .mask_width = agent->insertion_mask_width()}),
        batch(c.batch_size, replay.config()),
        sample_rng(c.seed, core::StreamPurpose::kReplaySample, 0),
        masks(static_cast<size_t>(c.num_envs) * agent->insertion_mask_width()) {
    if (c.diagnostics) diagnostics.emplace(spec, c.num_envs, c.batch_size);
    for (int i = 0; i < c.num_envs; ++i) {
      warmup_rng.emplace_back(c.seed, core::StreamPurpose::kWarmupActions, i);
    }
    loop.episode_start.assign(c.num_envs, 1);
    loop.episode_return.assign(c.num_envs, 0.0);
    loop.episode_length.assign(c.num_envs, 0);
  }

  TrainerConfig config;
  vecenv::TaskSpec spec;
  vecenv::VecEnv envs, eval_envs;
  vecenv::StepBuffers buffers, eval_buffers;
  std::unique_ptr<agents::Agent> agent;
  agents::ReplayBuffer replay;
  agents::SampledBatch batch;
  core::RngStream sample_rng;
  std::vector<uint8_t> masks;  // the insertion masks of one step's transitions
  std::vector<core::RngStream> warmup_rng;
  std::optional<ExplorationDiagnostics> diagnostics;
  LoopState loop;
};

Trainer::Trainer(std::shared_ptr<const vecenv::Task> task, const TrainerConfig& config,
                 const agents::AgentConfig& agent_config)
    : state_(std::make_unique<State>(std::move(task), config, agent_config)) {}

Trainer::~Trainer() = default;

agents::Agent& Trainer::agent() { return *state_->agent; }

int64_t Trainer::global_step() const { return state_->loop.step; }

namespace {

// One evaluation; nullopt when `control` asked to stop midway (nothing of it is kept).
std::optional<EvalRecord> RunEvaluation(core::ThreadPool& pool, vecenv::VecEnv& envs,
                                        vecenv::StepBuffers& buffers, agents::Agent& agent,
                                        int64_t global_step, uint64_t evaluation,
                                        TrainControl* control, const EvalObserver& observer = {}) {
  const int n = envs.num_envs(), act_dim = envs.spec().act_dim;
  const bool has_success = envs.spec().has_success;
  EvalRecord record{global_step, std::vector<double>(n, 0.0), std::vector<int64_t>(n, 0), {}};
  if (has_success) record.successes.assign(n, 0);
  std::vector<uint8_t> done(n, 0), success(has_success ? n : 0, 0);
  vecenv::StepOutput out = buffers.view();
  if (has_success) out.success = success.data();
  std::vector<float> actions(static_cast<size_t>(n) * act_dim);
  envs.ReseedResetStreams(evaluation);
  agent.BeginEvaluation(evaluation);
  envs.Reset(pool, buffers.obs_view());
  if (observer) observer(envs, record, done);
  int remaining = n;
  while (remaining > 0) {
    if (control != nullptr && control->StopRequested()) return std::nullopt;
    agent.ActEval(pool, buffers.obs_view(), {actions.data(), n, act_dim});
    envs.Step(pool, {actions.data(), n, act_dim}, out);
    for (int i = 0; i < n; ++i) {
      if (done[i]) continue;
      record.returns[i] += buffers.reward[i];
      ++record.lengths[i];
      if (buffers.terminated[i] || buffers.truncated[i]) {
        // The step that ended the episode: its success is the episode's (at its last step).
        if (has_success) record.successes[i] = success[i];
        done[i] = 1;
        --remaining;
      }
    }
    if (observer) observer(envs, record, done);
  }
  return record;
}

}  // namespace

EvalRecord Trainer::Evaluate(core::ThreadPool& pool, int64_t global_step, uint64_t evaluation,
                             const EvalObserver& observer) {
  State& s = *state_;
  return *RunEvaluation(pool, s.eval_envs, s.eval_buffers, *s.agent, global_step, evaluation,
                        nullptr, observer);
}

TrainResult Trainer::Run(core::ThreadPool& pool, TrainSink* sink, core::PhaseTimer* timer,
                         TrainControl* control) {
  using core::PhaseTimer;
  State& s = *state_;
  LoopState& L = s.loop;
  TrainSink null_sink;
  if (sink == nullptr) sink = &null_sink;
  TrainControl never;
  if (control == nullptr) control = &never;
  const TrainerConfig& c = s.config;
  const int n = c.num_envs, obs_dim = s.spec.obs_dim, act_dim = s.spec.act_dim;
  std::vector<float> actions(static_cast<size_t>(n) * act_dim);
  std::vector<float> obs_before(static_cast<size_t>(n) * obs_dim);
  std::vector<uint8_t> keep(n, 1);
  const auto finish = [&](bool stopped) {
    PhaseTimer::Stop(timer);
    TrainResult result;
    result.stopped = stopped;
    if (!stopped && c.stop_when_solved > 0 && SolvedStreak(L.evals) >= c.stop_when_solved) {
      result.solved = true;
      const size_t first = L.evals.size() - static_cast<size_t>(c.stop_when_solved);
      result.solved_step = L.evals[first].global_step;
    }
    result.evals = L.evals;
    result.env_steps = L.step;
    result.updates = s.agent->num_updates();
    result.episodes = L.episodes;
    result.physics_resets = s.envs.TotalCounters().physics_resets;
    return result;
  };

  // Solved: the last stop_when_solved evaluations had success rate 1 (a run resumed from the
  // checkpoint written when it was solved does nothing more).
  const auto solved = [&] {
    return c.stop_when_solved > 0 && SolvedStreak(L.evals) >= c.stop_when_solved;
  };
  if (solved()) return finish(false);
  if (!L.started) {
    PhaseTimer::Switch(timer, kTrainPhaseEnv);
    s.envs.Reset(pool, s.buffers.obs_view());
    L.started = true;
  }
  while (true) {
    // Updates owed by the last iteration (all of them before anything else).
    while (L.update_credit >= 1.0 && s.replay.size() > 0) {
      if (control->StopRequested()) return finish(true);
      PhaseTimer::Switch(timer, kTrainPhaseBuffer);
      s.replay.Sample(pool, s.batch.batch_size, s.sample_rng, s.batch);
      PhaseTimer::Switch(timer, kTrainPhaseUpdate);
      const std::span<const agents::Metric> m = s.agent->Update(pool, s.batch);
      L.update_credit -= 1.0;
      PhaseTimer::Switch(timer, kTrainPhaseLogging);
      sink->OnUpdate(L.step, s.agent->num_updates(), m);
    }
    // The evaluation owed: at step 0, after crossing a multiple of eval_frequency, at the end.
    const bool finished = L.step >= c.total_timesteps;
    if (L.eval_pending || finished) {
      PhaseTimer::Switch(timer, kTrainPhaseLogging);
      sink->OnEvalStart(L.step);
      const EvalObserver observer = sink->ObserveEval(L.step);
      PhaseTimer::Switch(timer, kTrainPhaseEval);
      std::optional<EvalRecord> eval = RunEvaluation(pool, s.eval_envs, s.eval_buffers, *s.agent,
                                                     L.step, L.evals.size(), control, observer);
      if (!eval) return finish(true);
      L.evals.push_back(std::move(*eval));
      L.eval_pending = false;
      std::optional<DiagnosticsRecord> diagnostics;
      if (s.diagnostics) {  // still timed as eval: they read the networks
        diagnostics = s.diagnostics->Measure(
            pool, L.step, *s.agent, s.replay, s.agent->num_updates() > 0 ? &s.batch : nullptr);
      }
      PhaseTimer::Switch(timer, kTrainPhaseLogging);
      if (diagnostics) sink->OnDiagnostics(*diagnostics);
      sink->OnEval(L.evals.back());
      if (solved()) break;
    }
    if (finished) break;
    if (control->StopRequested()) return finish(true);
    if (control->CheckpointDue(L.step)) {
      PhaseTimer::Switch(timer, kTrainPhaseLogging);
      control->Checkpoint(L.step);
    }

    // One step of every training env.
    PhaseTimer::Switch(timer, kTrainPhaseAct);
    if (L.step < c.warmup_steps) {
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < act_dim; ++j) {
          actions[size_t(i) * act_dim + j] = static_cast<float>(s.warmup_rng[i].Uniform(-1, 1));
        }
      }
    } else {
      s.agent->Act(pool, s.buffers.obs_view(), L.episode_start, {actions.data(), n, act_dim});
    }
    PhaseTimer::Switch(timer, kTrainPhaseBuffer);
    obs_before = s.buffers.obs;
    PhaseTimer::Switch(timer, kTrainPhaseEnv);
    vecenv::StepOutput out = s.buffers.view();
    if (s.diagnostics) out.projection = s.diagnostics->projection_buffer();
    s.envs.Step(pool, {actions.data(), n, act_dim}, out);
    PhaseTimer::Switch(timer, kTrainPhaseBuffer);
    for (int i = 0; i < n; ++i) keep[i] = !s.buffers.physics_reset[i];
    if (!s.masks.empty()) s.agent->DrawInsertionMasks(n, s.masks);
    s.replay.Add({obs_before.data(), n, obs_dim}, {actions.data(), n, act_dim},
                 s.buffers.reward, {s.buffers.final_obs.data(), n, obs_dim},
                 s.buffers.terminated, s.buffers.truncated, keep, s.masks);
    PhaseTimer::Switch(timer, kTrainPhaseLogging);
    if (s.diagnostics) {
      s.diagnostics->OnStep(s.buffers.reward, s.buffers.terminated, s.buffers.truncated);
    }
    const int64_t step_before = L.step;
    L.step += n;
    for (int i = 0; i < n; ++i) {
      L.episode_return[i] += s.buffers.reward[i];
      ++L.episode_length[i];
      L.episode_start[i] = s.buffers.terminated[i] || s.buffers.truncated[i];
      if (L.episode_start[i]) {
        sink->OnEpisode({L.step, i, L.episode_return[i], L.episode_length[i],
                         s.buffers.physics_reset[i] != 0});
        ++L.episodes;
        L.episode_return[i] = 0.0;
        L.episode_length[i] = 0;
      }
    }
    if (L.step > c.warmup_steps) {
      L.update_credit +=
          c.updates_per_step * static_cast<double>(L.step - std::max(step_before, c.warmup_steps));
    }
    L.eval_pending =
        L.step / c.eval_frequency != step_before / c.eval_frequency && L.step < c.total_timesteps;
  }
  return finish(false);
}

namespace {

struct LoopRecord {  // no padding: equal states give equal checkpoint bytes
  int64_t started, eval_pending, step, episodes, num_evals, eval_envs;
  double update_credit;
};
static_assert(sizeof(LoopRecord) == 7 * 8);

}  // namespace

void Trainer::SaveState(core::CheckpointWriter& w) const {
  const State& s = *state_;
  const LoopState& L = s.loop;
  const int64_t eval_envs = s.config.eval_episodes;
  core::AddValue(w, "trainer.loop",
                 LoopRecord{L.started, L.eval_pending, L.step, L.episodes,
                            static_cast<int64_t>(L.evals.size()), eval_envs, L.update_credit});
  core::AddArray(w, "trainer.episode_start", std::span<const uint8_t>(L.episode_start));
  core::AddArray(w, "trainer.episode_return", std::span<const double>(L.episode_return));
  core::AddArray(w, "trainer.episode_length", std::span<const int64_t>(L.episode_length));
  core::AddArray(w, "trainer.obs", std::span<const float>(s.buffers.obs));
  std::vector<int64_t> eval_steps, eval_lengths;
  std::vector<double> eval_returns;
  std::vector<uint8_t> eval_success;
  for (const EvalRecord& e : L.evals) {
    eval_steps.push_back(e.global_step);
    eval_returns.insert(eval_returns.end(), e.returns.begin(), e.returns.end());
    eval_lengths.insert(eval_lengths.end(), e.lengths.begin(), e.lengths.end());
    eval_success.insert(eval_success.end(), e.successes.begin(), e.successes.end());
  }
  core::AddValue(w, "trainer.sample_rng", s.sample_rng.state());
  agents::SaveStreams(w, "trainer.warmup_rng", s.warmup_rng);
  w.AddCopy("trainer.eval_steps", std::as_bytes(std::span<const int64_t>(eval_steps)));
  w.AddCopy("trainer.eval_returns", std::as_bytes(std::span<const double>(eval_returns)));
  w.AddCopy("trainer.eval_lengths", std::as_bytes(std::span<const int64_t>(eval_lengths)));
  // Only with has_success: the checkpoints of every other task keep their bytes.
  if (s.spec.has_success) {
    w.AddCopy("trainer.eval_success", std::as_bytes(std::span<const uint8_t>(eval_success)));
  }
  s.envs.SaveState(w, "envs");
  s.replay.SaveState(w, "replay");
  if (s.diagnostics) {
    s.diagnostics->SaveState(w, "diagnostics");
    core::AddArray(w, "diagnostics.last_batch_obs", std::span<const float>(s.batch.obs));
    core::AddArray(w, "diagnostics.last_batch_actions", std::span<const float>(s.batch.action));
  }
  s.agent->SaveState(w, "agent");
}

int Trainer::LoadState(const core::CheckpointReader& r) {
  State& s = *state_;
  LoopState& L = s.loop;
  const auto rec = core::ReadValue<LoopRecord>(r, "trainer.loop");
  const int64_t max_evals = s.config.total_timesteps / s.config.eval_frequency + 2;
  if (rec.step < 0 || rec.step > s.config.total_timesteps + s.config.num_envs ||
      rec.num_evals < 0 || rec.num_evals > max_evals || rec.episodes < 0 ||
      rec.eval_envs != s.config.eval_episodes || !(rec.update_credit >= 0) ||
      rec.update_credit > 1e9 || (rec.started | rec.eval_pending) > 1) {
    core::Fail(core::ErrorKind::kInputData,
               "checkpoint {}: its loop state (step {}, {} evaluations of {} episodes) does not "
               "fit this run (at most {} steps, {} episodes per evaluation)",
               r.path().string(), rec.step, rec.num_evals, rec.eval_envs,
               s.config.total_timesteps, s.config.eval_episodes);
  }
  L.started = rec.started != 0;
  L.eval_pending = rec.eval_pending != 0;
  L.step = rec.step;
  L.episodes = rec.episodes;
  L.update_credit = rec.update_credit;
  core::ReadArray(r, "trainer.episode_start", std::span<uint8_t>(L.episode_start));
  core::ReadArray(r, "trainer.episode_return", std::span<double>(L.episode_return));
  core::ReadArray(r, "trainer.episode_length", std::span<int64_t>(L.episode_length));
  core::ReadArray(r, "trainer.obs", std::span<float>(s.buffers.obs));
  s.sample_rng.set_state(core::ReadValue<core::RngStream::State>(r, "trainer.sample_rng"));
  agents::LoadStreams(r, "trainer.warmup_rng", s.warmup_rng);
  const size_t e = static_cast<size_t>(rec.num_evals), per = static_cast<size_t>(rec.eval_envs);
  std::vector<int64_t> eval_steps(e), eval_lengths(e * per);
  std::vector<double> eval_returns(e * per);
  core::ReadArray(r, "trainer.eval_steps", std::span<int64_t>(eval_steps));
  core::ReadArray(r, "trainer.eval_returns", std::span<double>(eval_returns));
  core::ReadArray(r, "trainer.eval_lengths", std::span<int64_t>(eval_lengths));
  std::vector<uint8_t> eval_success;
  if (s.spec.has_success) {
    // Without them the resumed run could neither report nor stop on success (and its eval.csv
    // would change columns midway): refused rather than continued differently.
    if (!r.Has("trainer.eval_success")) {
      core::Fail(core::ErrorKind::kInputData,
                 "checkpoint {}: it has no evaluation successes (written before {} recorded "
                 "them); start a new run",
                 r.path().string(), s.spec.id);
    }
    eval_success.resize(e * per);
    core::ReadArray(r, "trainer.eval_success", std::span<uint8_t>(eval_success));
    for (size_t i = 0; i < eval_success.size(); ++i) {
      if (eval_success[i] > 1) {
        core::Fail(core::ErrorKind::kInputData,
                   "checkpoint {}: evaluation success {} is {}, expected 0 or 1", r.path().string(),
                   i, eval_success[i]);
      }
    }
  }
  L.evals.clear();
  for (size_t i = 0; i < e; ++i) {
    EvalRecord& record = L.evals.emplace_back(EvalRecord{
        eval_steps[i],
        {eval_returns.begin() + i * per, eval_returns.begin() + (i + 1) * per},
        {eval_lengths.begin() + i * per, eval_lengths.begin() + (i + 1) * per},
        {}});
    if (s.spec.has_success) {
      record.successes.assign(eval_success.begin() + i * per, eval_success.begin() + (i + 1) * per);
    }
  }
  const int approximate = s.envs.LoadState(r, "envs");
  s.replay.LoadState(r, "replay");
  if (s.diagnostics) {
    s.diagnostics->LoadState(r, "diagnostics");
    core::ReadArray(r, "diagnostics.last_batch_obs", std::span<float>(s.batch.obs));
    core::ReadArray(r, "diagnostics.last_batch_actions", std::span<float>(s.batch.action));
  }
  s.agent->LoadState(r, "agent");
  return approximate;
}

void MultiSink::OnEpisode(const EpisodeRecord& e) {
  for (TrainSink* s : sinks_) s->OnEpisode(e);
}
void MultiSink::OnUpdate(int64_t step, int64_t update, std::span<const agents::Metric> m) {
  for (TrainSink* s : sinks_) s->OnUpdate(step, update, m);
}
void MultiSink::OnEvalStart(int64_t step) {
  for (TrainSink* s : sinks_) s->OnEvalStart(step);
}
EvalObserver MultiSink::ObserveEval(int64_t step) {
  std::vector<EvalObserver> observers;
  for (TrainSink* s : sinks_) {
    if (EvalObserver o = s->ObserveEval(step)) observers.push_back(std::move(o));
  }
  if (observers.empty()) return {};
  return [observers = std::move(observers)](const vecenv::VecEnv& envs, const EvalRecord& so_far,
                                            std::span<const uint8_t> done) {
    for (const EvalObserver& o : observers) o(envs, so_far, done);
  };
}
void MultiSink::OnEval(const EvalRecord& e) {
  for (TrainSink* s : sinks_) s->OnEval(e);
}
void MultiSink::OnDiagnostics(const DiagnosticsRecord& d) {
  for (TrainSink* s : sinks_) s->OnDiagnostics(d);
}

}  // namespace pbac::train
