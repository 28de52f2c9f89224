// `pbac report RUN_OR_SWEEP_DIRS... --out DIR`: the runs found under the folders, grouped and
// compared (report/report.h), written as report.md, report.json, report.csv and PNG figures.
#pragma once

#include <string>
#include <vector>

namespace pbac::app {

struct ReportArgs {
  std::vector<std::string> inputs;
  std::string out = "reports";  // not "report": that is the source folder of the report module
  std::string baseline = "pbac";
  int reps = 50'000;
  uint64_t seed = 1;
  std::vector<std::string> thresholds;    // TASK=VALUE
  std::vector<std::string> score_ranges;  // TASK=LO:HI
  bool figures = true;
  std::vector<double> heatmap_steps;
  bool copy_runs = false;
  std::vector<std::string> groups;  // empty: every run; else runs of these groups only
};

int RunReportCommand(const ReportArgs& args);

}  // namespace pbac::app
