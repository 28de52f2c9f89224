// The training loop: VecEnv + replay buffer + an agent (any algorithm of agents/registry.h),
// with periodic evaluation.
//
//   train::Trainer trainer(task, trainer_config, *agents::MakeAgentConfig("pbac"));
//   train::TrainResult result = trainer.Run(pool, &sink);
//
// One iteration steps every training env once (num_envs transitions):
//   1. actions: uniform in [-1, 1] while fewer than warmup_steps transitions were collected
//      (stream (seed, kWarmupActions, env)), else the agent's posterior-head action;
//   2. VecEnv::Step; the transitions go into the replay buffer, except physics-fault steps
//      (physics_reset), which are not valid transitions;
//   3. once warm-up is over, updates_per_step · num_envs gradient updates are due (fractional
//      credit carries over, so 0.25 means one update every 4 transitions);
//   4. evaluation at step 0 and whenever the step count crosses a multiple of eval_frequency,
//      and once more at the end, followed by the exploration diagnostics (config.diagnostics).
//      With stop_when_solved = N > 0, the run ends (a normal end, not a stop) right after the
//      N-th evaluation in a row whose success rate is 1 (TrainResult::solved).
// Evaluation e (0, 1, ...) runs eval_episodes envs side by side, one episode each, with the
// agent's evaluation action (the Bayesian model average of the heads); on a task with
// has_success it records each episode's success at its last step (Meta-World's protocol:
// info["success"] at step 500, not whether it succeeded at some step). Its env resets and noise
// come from streams keyed by e alone (VecEnv::ReseedResetStreams, Agent::BeginEvaluation), so an
// evaluation never depends on an earlier or abandoned one. Everything is deterministic for a
// seed, whatever the thread count.
//
// Checkpoints and stopping: Run polls a TrainControl at safe points: after every update, after
// every evaluation step and at every iteration boundary. A stop leaves the trainer in a
// consistent state (an evaluation cut short is simply owed again), which SaveState captures;
// LoadState into a trainer built with the same task and config, then Run, continues exactly as
// the uninterrupted run would have: same sink calls, same numbers, same final state.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "agents/agent.h"
#include "agents/train/exploration_diagnostics.h"
#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "core/phase_timer.h"
#include "core/settings.h"
#include "vecenv/task.h"

namespace pbac::vecenv {
class VecEnv;
}  // namespace pbac::vecenv

namespace pbac::train {

struct TrainerConfig {
  int64_t total_timesteps = 1'000'000;
  int64_t warmup_steps = 10'000;
  int num_envs = 1;
  double updates_per_step = 1.0;
  int64_t eval_frequency = 20'000;
  int eval_episodes = 10;
  int batch_size = 256;  // every algorithm's (the paper's) minibatch
  int64_t buffer_size = 1'000'000;
  uint64_t seed = 1;
  // The exploration diagnostics (agents/train/exploration_diagnostics.h) at every evaluation.
  bool diagnostics = true;
  // training.stop_when_solved: 0 = off; N > 0 ends the run after the N-th consecutive
  // evaluation with success rate 1.0 (every episode successful at its last step). Only for
  // tasks with TaskSpec::has_success (the Trainer refuses others, kUsage).
  int stop_when_solved = 0;

  void Validate() const;  // throws core::Error(kUsage) naming the training.* key
};

// The keys of TrainerConfig (training.*, env.num_envs) bound to `config`, with their ranges; seed
// is the run's system.seed.
void RegisterSettings(core::Settings& settings, TrainerConfig& config);

// The dimensions the Trainer builds its agent with: the task's, the envs', the evaluation batch,
// the minibatch and the seed.
agents::AgentDims AgentDimsFor(const vecenv::TaskSpec& spec, const TrainerConfig& config);

// The memory a Trainer for (task, config, agent) allocates, by part, computed without allocating.
struct TrainerMemory {
  int64_t agent = 0;   // networks, targets, gradients, optimizer state, workspaces, update vectors
  int64_t replay = 0;  // the replay buffer and one sampled batch
  int64_t envs = 0;    // training and evaluation envs with their step buffers
  int64_t total() const;
};
TrainerMemory EstimateTrainerMemory(const vecenv::Task& task, const TrainerConfig& config,
                                    const agents::AgentConfig& agent);
// Refuses (core::Error(kUsage)) a run whose estimate exceeds the machine's memory
// (agents::MachineMemory: physical memory or the cgroup limit), naming each part with the keys
// that drive it, the estimate and the memory; the Trainer calls it before allocating anything.
void RequireTrainerMemory(const vecenv::Task& task, const TrainerConfig& config,
                          const agents::AgentConfig& agent);

// One finished training episode.
struct EpisodeRecord {
  int64_t global_step;  // transitions collected when it ended
  int env;
  double episode_return;
  int64_t length;
  bool physics_reset;
};

// One evaluation: the return and length of every eval episode, and on a task with has_success
// whether it succeeded at its last step.
struct EvalRecord {
  int64_t global_step;
  std::vector<double> returns;
  std::vector<int64_t> lengths;
  std::vector<uint8_t> successes;  // one per episode (0 or 1) with has_success, else empty
  double mean_return() const;
  bool has_success() const { return !successes.empty(); }
  double success_rate() const;  // the share of successful episodes; NaN without has_success
};

// How many evaluations at the end of `evals` in a row have success rate 1.0 (0 when the last
// has not, or has no success record).
int SolvedStreak(std::span<const EvalRecord> evals);

// Called by an evaluation after the envs' reset and after every step, with the returns and
// lengths so far and which episodes have ended (an ended env has already been reset into an
// episode the evaluation does not count). Must not change the envs.
using EvalObserver = std::function<void(const vecenv::VecEnv& envs, const EvalRecord& so_far,
                                        std::span<const uint8_t> done)>;

// Where the loop reports what happened. Default implementations ignore everything.
class TrainSink {
 public:
  virtual ~TrainSink() = default;
  virtual void OnEpisode(const EpisodeRecord& /*episode*/) {}
  virtual void OnUpdate(int64_t /*global_step*/, int64_t /*update*/,
                        std::span<const agents::Metric> /*metrics*/) {}
  // Evaluation episodes begin at `global_step` (OnEval follows unless the run is stopped).
  virtual void OnEvalStart(int64_t /*global_step*/) {}
  // What watches the evaluation starting at `global_step` (after OnEvalStart): empty for none.
  virtual EvalObserver ObserveEval(int64_t /*global_step*/) { return {}; }
  virtual void OnEval(const EvalRecord& /*eval*/) {}
  // With TrainerConfig::diagnostics: the diagnostics at the end of each evaluation, just before
  // its OnEval (so a resumed run never reports an evaluation's diagnostics twice).
  virtual void OnDiagnostics(const DiagnosticsRecord& /*diagnostics*/) {}
};

struct TrainResult {
  bool stopped = false;  // TrainControl::StopRequested ended the run early
  // stop_when_solved ended the run (a normal end: not `stopped`): the last stop_when_solved
  // evaluations all had success rate 1.0; solved_step is the global step of the first of them.
  bool solved = false;
  int64_t solved_step = -1;
  std::vector<EvalRecord> evals;  // every evaluation of the run, including those before a resume
  int64_t env_steps = 0;
  int64_t updates = 0;
  int64_t episodes = 0;
  int64_t physics_resets = 0;
};

// The phases of the loop a core::PhaseTimer passed to Run times (pbac-bench train):
//   env      VecEnv::Step (and the first Reset)
//   act      training actions: the warm-up's uniform draws or Agent::Act
//   buffer   replay-buffer insertion (with the copy of the pre-step observations) and sampling
//   update   Agent::Update
//   eval     evaluation episodes
//   logging  episode bookkeeping and every TrainSink call (the run folder, the progress line)
enum TrainPhase : int {
  kTrainPhaseEnv,
  kTrainPhaseAct,
  kTrainPhaseBuffer,
  kTrainPhaseUpdate,
  kTrainPhaseEval,
  kTrainPhaseLogging,
  kNumTrainPhases
};
inline constexpr std::array<const char*, kNumTrainPhases> kTrainPhaseNames = {
    "env", "act", "buffer", "update", "eval", "logging"};

// Safe points of the loop, for the caller's checkpoints and signals. Default: never stop, never
// checkpoint.
class TrainControl {
 public:
  virtual ~TrainControl() = default;
  // Polled after every update, after every evaluation step and before every iteration; true
  // ends Run at once (result.stopped) in a state SaveState can capture.
  virtual bool StopRequested() { return false; }
  // Polled before every iteration (after the updates and the evaluation owed): true calls
  // Checkpoint(step) there.
  virtual bool CheckpointDue(int64_t /*global_step*/) { return false; }
  virtual void Checkpoint(int64_t /*global_step*/) {}
};

class Trainer {
 public:
  Trainer(std::shared_ptr<const vecenv::Task> task, const TrainerConfig& config,
          const agents::AgentConfig& agent_config);
  ~Trainer();

  // With a timer (of kTrainPhaseNames), the wall time of each phase is added to it; the timer
  // only reads the clock, so every result and sink call is the same with or without one.
  // Runs (or, after LoadState or a stop, continues) the loop to total_timesteps, or until
  // solved (stop_when_solved): a run already solved when Run is called (its checkpoint was
  // written after the solving evaluation) returns at once, doing nothing.
  TrainResult Run(core::ThreadPool& pool, TrainSink* sink = nullptr,
                  core::PhaseTimer* timer = nullptr, TrainControl* control = nullptr);
  agents::Agent& agent();
  // Evaluates the current agent (eval_episodes episodes) as Run's evaluation number
  // `evaluation` would. `observer` (pbac render) sees every state of it; it changes nothing.
  EvalRecord Evaluate(core::ThreadPool& pool, int64_t global_step, uint64_t evaluation = 0,
                      const EvalObserver& observer = {});
  int64_t global_step() const;

  // Checkpoint sections: the loop position, current observations, episode bookkeeping and the
  // evaluations so far ("trainer.*"), the training envs ("envs.*"), the replay buffer
  // ("replay.*"), the replay and warm-up streams, the evaluation successes on a task with
  // has_success ("trainer.eval_success"; a checkpoint of such a task without them, written
  // before they were recorded, is refused: kInputData), the diagnostics ("diagnostics.*", with the last
  // sampled batch's states and actions) and the agent ("agent.*"). Between Run calls
  // or inside TrainControl::Checkpoint only.
  // LoadState returns how many training envs could only be rebuilt approximately (a MuJoCo
  // build other than the saver's; 0 normally).
  void SaveState(core::CheckpointWriter& w) const;
  int LoadState(const core::CheckpointReader& r);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// Fans one stream of events out to several sinks, in order.
class MultiSink : public TrainSink {
 public:
  void Add(TrainSink* sink) { sinks_.push_back(sink); }
  void OnEpisode(const EpisodeRecord& e) override;
  void OnUpdate(int64_t step, int64_t update, std::span<const agents::Metric> m) override;
  void OnEvalStart(int64_t step) override;
  EvalObserver ObserveEval(int64_t step) override;  // every sink's, in order
  void OnEval(const EvalRecord& e) override;
  void OnDiagnostics(const DiagnosticsRecord& d) override;

 private:
  std::vector<TrainSink*> sinks_;
};

}  // namespace pbac::train
