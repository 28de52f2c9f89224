// What `pbac report` reads from a run folder (runs/{env}/{algo}/seed_NNN/{run_id}/): config.json,
// eval.csv, diagnostics.jsonl when the run wrote one, and, when the run finished, summary.json. Every file is checked as it is read: a
// missing or malformed file, a row that is not four numbers (five with the success column of a
// task with a success notion: step,episode,return,length,success, success 0 or 1), a non-finite
// return or steps that go back are refused naming the file (and line), so nothing wrong reaches
// a table.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace pbac::report {

// One visited cell of the coverage grid (agents/train/exploration_diagnostics.h).
struct CoverageCell {
  int x = 0, y = 0;
  int64_t visits = 0;
};

// diagnostics.jsonl: one entry per evaluation, in step order. Scalars NaN where the run had none
// yet (before the probe, the first update, the first ended episode).
struct RunDiagnostics {
  bool present = false;
  nlohmann::json coverage;  // the schema's projection: {x: {label, min, max}, y, cells_per_axis}, or null
  std::vector<double> steps, critic_std_probe, critic_std_batch, head_std_probe;
  std::vector<double> episodes, rewarded_episodes, rewarded_episode_share, coverage_cells;
  std::vector<std::vector<CoverageCell>> cells;  // per evaluation (empty without a projection)
};

struct RunData {
  std::filesystem::path dir;
  std::string env, algo;
  std::string label;  // logging.label ("" when not set): the group's name in the report
  int64_t seed = 0;
  nlohmann::json config;  // config.json's resolved "config"
  // The configuration without what differs between seeds of one experiment (system.seed,
  // system.threads, logging.*): runs with equal keys are seeds of one group.
  nlohmann::json group_config;
  int64_t max_steps = 0;
  bool finished = false;            // summary.json present (and complete)
  // summary.json says training.stop_when_solved ended the run ("stopped": "solved"): a finished
  // run whose evaluations stop before max_steps.
  bool stopped_solved = false;
  std::vector<double> eval_steps;   // one per evaluation, ascending
  std::vector<double> eval_means;   // the mean return of that evaluation's episodes
  std::vector<double> eval_mins, eval_maxs;  // and the lowest and highest episode return
  // The share of that evaluation's episodes successful at their last step (eval.csv's success
  // column); empty when the run's eval.csv has none (a task without a success notion).
  std::vector<double> eval_success;
  RunDiagnostics diagnostics;
};

// Completes run.group_config with the keys it lacks from `defaults` (a resolved configuration of
// the run's algorithm at its defaults, as run::DefaultRunConfig gives it; null: nothing): a run
// written before pbac added a key ran with that key's default behaviour, so it groups with the
// runs that record the default, and apart from those that set another value.
void FillDefaultKeys(RunData& run, const nlohmann::json& defaults);

// Run folders (a folder holding config.json) under each root, or the root itself, as paths below
// the roots given; without repeats (by canonical path), in canonical-path order; checkpoints/
// and logs/ are not searched.
std::vector<std::filesystem::path> FindRunFolders(const std::vector<std::filesystem::path>& roots);

// Reads one run folder (see the top of this file): core::Error(kInputData) or kNumerical naming
// the file; a run without any evaluation is refused (kInputData, "has no evaluations"). A
// diagnostics.jsonl line that is not an object of the documented fields, with steps ascending
// and cells inside the grid, is refused naming the file and line.
RunData ReadRun(const std::filesystem::path& dir);

// The files of a run folder that a committed result keeps (config.json, eval.csv, summary.json,
// diagnostics.jsonl; no checkpoints, metrics or timings), copied from `dir` into `dest` (created).
// kIo on failure.
void CopyRunSummaryFiles(const std::filesystem::path& dir, const std::filesystem::path& dest);

}  // namespace pbac::report
