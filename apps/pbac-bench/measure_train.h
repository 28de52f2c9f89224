// `pbac-bench train`: end-to-end env steps/s of real training (train::Trainer, PBAC) with the
// breakdown env / act / buffer / update / eval / logging (train::kTrainPhaseNames).
//
// Each repetition is one whole training run of `steps` env steps from a fresh Trainer (min_time_s
// does not apply); the warm-up (when warmup_s > 0) is one untimed run of min(steps,
// warmup_steps + 16 x num_envs) steps. The runs write no files: the logging phase is the
// trainer's bookkeeping and sink calls into an empty sink.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "bench/bench_agent.h"
#include "bench/measure.h"

namespace pbac::bench {

struct TrainRequest {
  AgentShape shape;
  std::string env = "hopper";
  int threads = 1;
  int num_envs = 1;
  double updates_per_step = 1.0;
  int64_t steps = 5000;
  int64_t warmup_steps = 1000;
  int eval_episodes = 10;
  int64_t eval_frequency = 0;  // 0: evaluate at the start and the end only
  uint64_t seed = 1;
  bool diagnostics = true;  // the exploration diagnostics at every evaluation (training.diagnostics)
};

// Throws core::Error(kUsage) for a bad request (flag names as pbac-bench spells them).
void ValidateTrainRequest(const TrainRequest& request);

// One point of the JSON schema (README.md, pbac-bench): bench "train", env_steps_per_s and
// updates_per_s (over the whole run, eval included), wall_s, phases (ms per run, median over
// repetitions), phase_share (fraction of the wall time), and the machine block.
nlohmann::json MeasureTrain(const TrainRequest& request, const MeasureOptions& options);

}  // namespace pbac::bench
