#include "apps/pbac/report_command.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <set>

#include <fmt/format.h>

#include "core/error.h"
#include "core/paths.h"
#include "report/report.h"
#include "report/run_data.h"
#include "run/run_config.h"

namespace pbac::app {
namespace {

namespace fs = std::filesystem;

double ParseValue(std::string_view text, std::string_view flag, std::string_view whole) {
  double v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v)) {
    core::Fail(core::ErrorKind::kUsage, "{} {}: \"{}\" is not a finite number", flag, whole, text);
  }
  return v;
}

// "TASK=REST" -> (TASK, REST).
std::pair<std::string, std::string> SplitTask(const std::string& text, std::string_view flag,
                                              std::string_view form) {
  const size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size()) {
    core::Fail(core::ErrorKind::kUsage, "{} {}: expected {}", flag, text, form);
  }
  return {text.substr(0, eq), text.substr(eq + 1)};
}

// A run's group name for --groups: its logging.label, else its algorithm.
const std::string& GroupName(const report::RunData& run) {
  return run.label.empty() ? run.algo : run.label;
}

// Drops the runs of every group not named; a name that matches no run is a usage error (a typo
// would otherwise pass as a smaller report).
void KeepGroups(const std::vector<std::string>& names, std::vector<report::RunData>& runs) {
  std::set<std::string> present;
  for (const report::RunData& run : runs) present.insert(GroupName(run));
  for (const std::string& name : names) {
    if (!present.contains(name)) {
      std::string known;
      for (const std::string& p : present) known += (known.empty() ? "" : ", ") + p;
      core::Fail(core::ErrorKind::kUsage, "--groups {}: no run of that group (the runs' groups: {})",
                 name, known);
    }
  }
  const std::set<std::string> wanted(names.begin(), names.end());
  std::erase_if(runs, [&](const report::RunData& run) { return !wanted.contains(GroupName(run)); });
}

}  // namespace

int RunReportCommand(const ReportArgs& args) {
  report::ReportOptions options;
  options.baseline = args.baseline;
  options.reps = args.reps;
  options.seed = args.seed;
  for (const std::string& t : args.thresholds) {
    const auto [task, value] = SplitTask(t, "--threshold", "TASK=VALUE");
    options.thresholds[task] = ParseValue(value, "--threshold", t);
  }
  for (const std::string& r : args.score_ranges) {
    const auto [task, range] = SplitTask(r, "--score-range", "TASK=LO:HI");
    const size_t colon = range.find(':');
    if (colon == std::string::npos) core::Fail(core::ErrorKind::kUsage, "--score-range {}: expected TASK=LO:HI", r);
    const double lo = ParseValue(range.substr(0, colon), "--score-range", r);
    const double hi = ParseValue(range.substr(colon + 1), "--score-range", r);
    if (!(hi > lo)) core::Fail(core::ErrorKind::kUsage, "--score-range {}: expected LO < HI", r);
    options.score_ranges[task] = {lo, hi};
  }
  options.heatmap_steps = args.heatmap_steps;
  core::RequireOutputFolder("--out", args.out);
  std::vector<fs::path> roots(args.inputs.begin(), args.inputs.end());
  const std::vector<fs::path> dirs = report::FindRunFolders(roots);
  if (dirs.empty()) {
    std::string given;
    for (const std::string& i : args.inputs) given += (given.empty() ? "" : ", ") + i;
    core::Fail(core::ErrorKind::kInputData,
               "no run folders in {} (a run folder holds config.json and eval.csv, as pbac train "
               "writes it)", given);
  }
  std::vector<report::RunData> runs;
  std::map<std::string, std::optional<nlohmann::json>> defaults;  // per algorithm, built once
  for (const fs::path& d : dirs) {
    runs.push_back(report::ReadRun(d));
    // Runs written before a key existed group with those at its default.
    const std::string& algo = runs.back().algo;
    auto it = defaults.find(algo);
    if (it == defaults.end()) it = defaults.emplace(algo, run::DefaultRunConfig(algo)).first;
    if (it->second) report::FillDefaultKeys(runs.back(), *it->second);
  }
  if (!args.groups.empty()) KeepGroups(args.groups, runs);
  const nlohmann::json r = report::BuildReport(runs, options);
  if (!r["unfinished"].empty()) {
    std::fprintf(stderr, "pbac report: %zu unfinished run(s) left out of the statistics and listed "
                 "in the report\n", r["unfinished"].size());
  }
  report::WriteReport(r, args.out, args.figures);
  if (args.copy_runs) {
    for (const report::RunData& run : runs) {
      const fs::path dest = fs::path(args.out) / "runs" / run.env / run.algo /
                            fmt::format("seed_{:03d}", run.seed) / run.dir.filename();
      if (fs::weakly_canonical(dest) != fs::weakly_canonical(run.dir)) {
        report::CopyRunSummaryFiles(run.dir, dest);
      }
    }
  }
  std::printf("pbac report: %zu runs in %zu groups on %zu task(s) -> %s\n", runs.size() - r["unfinished"].size(),
              r["groups"].size(), r["tasks"].size(), (fs::path(args.out) / "report.md").string().c_str());
  return 0;
}

}  // namespace pbac::app
