// `pbac report`: runs grouped by (task, algorithm, configuration without the seed) and compared
// the way the deep-RL literature and the PBAC paper compare them.
//
//   std::vector<report::RunData> runs;  for (dir : report::FindRunFolders(inputs)) runs.push_back(report::ReadRun(dir));
//   const nlohmann::json r = report::BuildReport(runs, options);
//   report::WriteReport(r, out_dir, /*figures=*/true);   // report.md/.json/.csv, PNG figures
//
// Per group: seeds; final return (the last evaluation's mean return) and AULC (the evaluation
// curve's normalised area, as summary.json's normalized_auc), each as mean ± std and IQM with a
// 95 % stratified percentile-bootstrap interval; steps to solve (statistics.h) against the task's
// threshold, with how many seeds solved it. Per task, the baseline algorithm against every other
// group: the paired one-sided t-test over the seeds both have (at least 2), else Welch's test (and
// the report says which), on final return and on AULC, and the probability of improvement with
// its interval. Across tasks (algorithms run on every task): the IQM of normalised final returns
// with its interval and the performance profile; a score is normalised by the task's range of
// final returns over every run in the report ((x - min) / (max - min)), or by --score-range.
// With diagnostics.jsonl in the runs, each group also gets its exploration diagnostics
// (report/diagnostics.h): curves, first rewarded step, coverage heat maps (over the steps every
// seed has: a run stopped when solved ends them).
// With eval.csv success columns in every seed of a group (tasks with a success notion), the
// group gets "success": steps to solve by success (per seed, StepsToSolve with threshold 1.0 on
// the evaluation success rates: the first evaluation of two in a row at which every episode
// succeeded at its last step), how many solved of how many and the median over those solved,
// the mean final success rate, where each run stopped when solved, and the mean success-rate
// curve with its interval; report.md gets a success table per task, report.csv four success
// columns, the task's curves figure a success panel (all only when some group has success).
// Runs that training.stop_when_solved ended (summary.json "stopped": "solved") are finished runs;
// in their group's curves they count at every step after their last evaluation with that
// evaluation's values held forward, and their AULC holds the last evaluation forward to
// max_steps (their final return is their last evaluation's).
// Unfinished runs (no summary.json) are listed as unfinished and left out of every statistic.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "report/run_data.h"

namespace pbac::report {

struct ReportOptions {
  std::string baseline = "pbac";  // an algorithm name or a group label
  int reps = 50'000;              // bootstrap resamples
  uint64_t seed = 1;              // of the resample streams
  std::map<std::string, double> thresholds;                     // task -> steps-to-solve threshold
  std::map<std::string, std::pair<double, double>> score_ranges;  // task -> (lo, hi) normalisation
  std::vector<double> heatmap_steps;  // coverage heat maps at these steps (none: the last)
};

// The default steps-to-solve threshold of a task (the table in report.cc), or nullopt.
std::optional<double> DefaultSolveThreshold(std::string_view task);

// The whole report as data (report.json). core::Error(kInputData) when there is no finished run
// or when two runs are the same seed of one group.
nlohmann::json BuildReport(const std::vector<RunData>& runs, const ReportOptions& options);

// Writes report.json, report.md, report.csv and comparisons.csv into `out` (created), and with
// `figures` the PNGs: curves_<task>.png per task, aggregate.png, and where the runs have
// diagnostics diagnostics_<task>.png and coverage_<task>_<step>.png. kIo on a failed write.
void WriteReport(const nlohmann::json& report, const std::filesystem::path& out, bool figures);

// One run's learning curve (evaluation mean return against env steps, shaded from the lowest to
// the highest episode return) as the PNG `path`; what `pbac train` leaves in a finished run's
// folder as curves.png. kIo when it cannot be drawn (plot::WriteFigures).
void WriteRunCurves(const RunData& run, const std::filesystem::path& path);

}  // namespace pbac::report
