// A run folder opened for what comes after training: evaluation, export and inference (pbac
// eval / export, the Python package's load_policy). Nothing is trained.
//
//   run::RunConfig run = run::LoadRunConfig(dir);                 // config.json, checked
//   const run::ModelSource source = run::ChooseModel(dir, "");    // final model, else newest checkpoint
//   auto trainer = run::LoadTrainedRun(dir, run, source);           // an agent with those weights
//   run::EvalActions(trainer->agent(), pool, obs, max_batch, actions);
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "agents/agent.h"
#include "run/run_config.h"
#include "agents/train/trainer.h"
#include "core/parallel.h"
#include "core/tensor_view.h"

namespace pbac::run {

// dir/config.json read back through the settings, validated: core::Error(kInputData) naming the
// file when it is missing, not JSON, or not a valid run configuration.
RunConfig LoadRunConfig(const std::filesystem::path& dir);

// Where the weights come from.
struct ModelSource {
  std::filesystem::path path;
  bool checkpoint = false;             // a checkpoint file (else a final_model.safetensors)
  std::vector<std::string> skipped;    // damaged checkpoints passed over, one line each
};

// `checkpoint`: "" (the final model, else the newest valid checkpoint of an unfinished run),
// "latest" (the newest valid checkpoint) or a checkpoint's path. Refusals: a run with neither
// (kInputData, "is unfinished"), a path that is not a file (kUsage).
ModelSource ChooseModel(const std::filesystem::path& dir, const std::string& checkpoint);

// A train::Trainer for `run` (dir's config, possibly with evaluation overrides: episodes, seed,
// threads) holding the weights of `source`. A checkpoint holds the agent's whole state shaped by
// the run as saved: it is loaded into an agent of that shape (after checking that it belongs to
// this run's configuration, kInputData otherwise) and its weights copied over.
std::unique_ptr<train::Trainer> LoadTrainedRun(const std::filesystem::path& dir, RunConfig& run,
                                        const ModelSource& source);

// The agent's evaluation actions for every row of `obs` ([rows x obs_dim] -> [rows x act_dim]):
// BeginEvaluation(0), then ActEval on chunks of at most `max_batch` rows (the agent's
// max_eval_batch), exactly as an evaluation's first step calls it.
void EvalActions(agents::Agent& agent, core::ThreadPool& pool, core::MatrixView<const float> obs,
                 int max_batch, core::MatrixView<float> actions);

}  // namespace pbac::run
