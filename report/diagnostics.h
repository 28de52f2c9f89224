// The exploration diagnostics part of `pbac report` (what diagnostics.jsonl holds, per group of
// seeds): the curves of the critics' and heads' disagreement, of the share of rewarded training
// episodes and of the visited cells over training, the first step by which a training episode
// was paid, and visitation heat maps of the coverage grid summed over seeds.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "plot/plot.h"
#include "report/run_data.h"

namespace pbac::report {

// A group's diagnostics, or null when any of its runs has no diagnostics.jsonl:
//   steps                   the evaluation steps every run of the group has
//   series.<name>           {mean, lo, hi} over seeds at those steps (NaN values left out; lo and
//                           hi the lowest and highest seed) for critic_std_probe,
//                           critic_std_batch, head_std_probe, rewarded_episode_share,
//                           coverage_cells
//   first_rewarded_step     per seed: the first evaluation step by which a training episode had
//                           been paid (rewarded_episodes > 0), or null
//   final                   each series' mean at the last common step
//   coverage                null, or the projection with heatmaps: [{step, grid}] where grid is
//                           the row-major (y, then x) sum over seeds of the visits up to the
//                           last common step <= each requested step (all requested steps that
//                           map to one step give one map; with none requested, the last step)
nlohmann::json GroupDiagnostics(const std::vector<const RunData*>& runs,
                                const std::vector<double>& heatmap_steps);

// The Markdown section of one task (empty when none of its groups has diagnostics), naming
// the figures DiagnosticsFigures writes.
std::string DiagnosticsMarkdown(const nlohmann::json& report, const std::string& task);

// diagnostics_<task>.png (the curves) and coverage_<task>_<step>.png (one heat map per group)
// for every task with diagnostics; `file_safe` turns a task id into a file-name part.
std::vector<plot::Figure> DiagnosticsFigures(const nlohmann::json& report,
                                             const std::filesystem::path& out,
                                             std::string (*file_safe)(std::string));

}  // namespace pbac::report
