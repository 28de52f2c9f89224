// A small line plot written as PNG with cairo: one or more panels side by side, each with
// axes, tick labels, axis titles, a legend, and per-point min..max bars. pbac-bench sweep draws
// throughput against the swept parameter with it.
//
//   bench::PlotPanel panel{"updates/s against K", "num_critics (K)", "updates/s", {series}};
//   bench::WritePlotPng("bench_results/sweep.png", "pbac-bench sweep: hopper", {panel});
#pragma once

#include <string>
#include <vector>

namespace pbac::bench {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y, y_min, y_max;  // y_min / y_max: empty, or one per point
};

struct PlotPanel {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
};

// `title` may hold several lines (\n): the first in bold. Throws core::Error(kIo) naming the path if the file cannot be written. Non-finite points are
// skipped.
void WritePlotPng(const std::string& path, const std::string& title,
                  const std::vector<PlotPanel>& panels, const std::string& footer = "");

}  // namespace pbac::bench
