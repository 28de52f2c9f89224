// The training loop: VecEnv + replay buffer + PBAC, with periodic evaluation.
//
//   train::Trainer trainer(task, trainer_config, pbac_config);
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
//      and once more at the end.
// Evaluation runs eval_episodes envs side by side (their own reset streams, kEvalEnvReset),
// one episode each, with the agent's evaluation action (the Bayesian model average of the
// heads). Everything is deterministic for a seed, whatever the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "agents/pbac.h"
#include "agents/pbac_config.h"
#include "core/parallel.h"
#include "core/phase_timer.h"
#include "vecenv/task.h"

namespace pbac::train {

struct TrainerConfig {
  int64_t total_timesteps = 1'000'000;
  int64_t warmup_steps = 10'000;
  int num_envs = 1;
  double updates_per_step = 1.0;
  int64_t eval_frequency = 20'000;
  int eval_episodes = 10;
  int64_t buffer_size = 1'000'000;
  uint64_t seed = 1;

  void Validate() const;  // throws core::Error(kUsage) naming the training.* key
};

// One finished training episode.
struct EpisodeRecord {
  int64_t global_step;  // transitions collected when it ended
  int env;
  double episode_return;
  int64_t length;
  bool physics_reset;
};

// One evaluation: the return and length of every eval episode.
struct EvalRecord {
  int64_t global_step;
  std::vector<double> returns;
  std::vector<int64_t> lengths;
  double mean_return() const;
};

// Where the loop reports what happened. Default implementations ignore everything.
class TrainSink {
 public:
  virtual ~TrainSink() = default;
  virtual void OnEpisode(const EpisodeRecord& /*episode*/) {}
  virtual void OnUpdate(int64_t /*global_step*/, int64_t /*update*/,
                        const agents::PbacUpdateMetrics& /*metrics*/) {}
  virtual void OnEval(const EvalRecord& /*eval*/) {}
};

struct TrainResult {
  std::vector<EvalRecord> evals;
  int64_t env_steps = 0;
  int64_t updates = 0;
  int64_t episodes = 0;
  int64_t physics_resets = 0;
};

// The phases of the loop a core::PhaseTimer passed to Run times (pbac-bench train):
//   env      VecEnv::Step (and the first Reset)
//   act      training actions: the warm-up's uniform draws or Pbac::Act
//   buffer   replay-buffer insertion (with the copy of the pre-step observations) and sampling
//   update   Pbac::Update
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

class Trainer {
 public:
  Trainer(std::shared_ptr<const vecenv::Task> task, const TrainerConfig& config,
          const agents::PbacConfig& pbac_config);
  ~Trainer();

  // With a timer (of kTrainPhaseNames), the wall time of each phase is added to it; the timer
  // only reads the clock, so every result and sink call is the same with or without one.
  TrainResult Run(core::ThreadPool& pool, TrainSink* sink = nullptr,
                  core::PhaseTimer* timer = nullptr);
  agents::Pbac& agent();
  // Evaluates the current agent (eval_episodes episodes), as Run does.
  EvalRecord Evaluate(core::ThreadPool& pool, int64_t global_step);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace pbac::train
