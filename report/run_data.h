// What `pbac report` reads from a run folder (runs/{env}/{algo}/seed_NNN/{run_id}/): config.json,
// eval.csv and, when the run finished, summary.json. Every file is checked as it is read: a
// missing or malformed file, a row that is not four numbers, a non-finite return or steps that go
// back are refused naming the file (and line), so nothing wrong reaches a table.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace pbac::report {

struct RunData {
  std::filesystem::path dir;
  std::string env, algo;
  int64_t seed = 0;
  nlohmann::json config;  // config.json's resolved "config"
  // The configuration without what differs between seeds of one experiment (system.seed,
  // system.threads, logging.*): runs with equal keys are seeds of one group.
  nlohmann::json group_config;
  int64_t max_steps = 0;
  bool finished = false;            // summary.json present (and complete)
  std::vector<double> eval_steps;   // one per evaluation, ascending
  std::vector<double> eval_means;   // the mean return of that evaluation's episodes
  std::vector<double> eval_mins, eval_maxs;  // and the lowest and highest episode return
};

// Run folders (a folder holding config.json) under each root, or the root itself, as paths below
// the roots given; without repeats (by canonical path), in canonical-path order; checkpoints/
// and logs/ are not searched.
std::vector<std::filesystem::path> FindRunFolders(const std::vector<std::filesystem::path>& roots);

// Reads one run folder (see the top of this file): core::Error(kInputData) or kNumerical naming
// the file; a run without any evaluation is refused (kInputData, "has no evaluations").
RunData ReadRun(const std::filesystem::path& dir);

}  // namespace pbac::report
