// Commands on a run folder's trained model:
//   pbac eval --run DIR [--checkpoint latest|PATH] [--episodes N] [--threads T] [--seed S]
//             [--observations FILE.csv]
//   pbac export --run DIR [--checkpoint latest|PATH] [--out FILE]
// The run's config.json is re-read through the same strict parser as `pbac train`. The weights
// come from DIR/final_model.safetensors when the run finished (modelio/agent_export.h
// documents the tensor names), else from its newest valid checkpoint (a stopped, killed or
// preempted run); `--checkpoint latest` takes the newest valid checkpoint even of a finished run
// and `--checkpoint PATH` a given one, whose configuration must be this run's. Both commands say
// on stderr which file they used. A missing or damaged run folder, final model or checkpoint is
// an input-data error (exit 3); a run with neither a final model nor a checkpoint is reported as
// unfinished.
// `eval` plays fresh episodes from the eval envs' reset streams at their start (the initial
// states of the run's first evaluation) with the run's seed, or `--seed`, so it reproduces
// itself, not the run's last evaluation. With `--observations FILE.csv` it prints the evaluation
// actions of the given observations as CSV instead (apps/pbac/eval_actions.h).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "run/trained_run.h"

namespace pbac::app {

struct ModelArgs {
  std::string run_dir;
  std::string checkpoint;  // "" (final model, else the newest checkpoint), "latest" or a path
  bool allow_changed_model = false;  // a changed env.model_file warns instead of refusing
};

struct EvalArgs {
  ModelArgs model;
  std::optional<int> episodes, threads;  // default: the run's
  std::optional<int64_t> seed;           // default: the run's
  std::optional<std::string> observations;  // CSV file: print its actions, play no episodes
};

// "pbac COMMAND: using final model|checkpoint PATH" on stderr, after the damaged checkpoints
// that were passed over (eval, export, render).
void SayWhich(const char* command, const run::ModelSource& source);

int RunEvalCommand(const EvalArgs& args);
int RunExportCommand(const ModelArgs& args, const std::string& out_path);

}  // namespace pbac::app
