// PNG figures drawn by matplotlib: line panels (learning curves with bands, sweeps with error
// bars, step functions), grouped bars with intervals and heatmaps, one or more panels side by
// side under a title and above a footer.
//
//   plot::Figure fig{.path = "runs/sweep.png", .title = "pbac-bench sweep\nagent=pbac"};
//   plot::Panel& p = fig.panels.emplace_back();
//   p.title = "updates/s against K"; p.x_label = "K"; p.y_label = "updates/s";
//   p.bounds = plot::Bounds::kErrorBars;
//   p.series.push_back({"batch_size=256", {2, 5, 10}, {9e4, 5e4, 3e4},   // label, x, y
//                       {8e4, 4e4, 2e4}, {1e5, 6e4, 4e4}});                // lo, hi
//   plot::WriteFigures({fig});
//
// The drawing is plot/pbac_plot.py, embedded in the binary at build time and run by one python
// process per WriteFigures call (no shell; the figures travel as JSON on its stdin), so nothing
// is read from the source tree at run time. The interpreter must import matplotlib and numpy
// (Debian 12: python3-matplotlib, python3-numpy; scripts/install_deps.sh installs them).
//
// Data conventions: non-finite values (NaN, ±inf) are not drawn (a line breaks at such a point,
// a bar or heatmap cell is left empty). A series' colour is chosen by its label, the same in
// every panel of a figure. Malformed figures (mismatched lengths, an empty path, a grid whose
// size is not rows x cols) are caller bugs: PBAC_CHECK (core::Error kInternal).
#pragma once

#include <string>
#include <vector>

namespace pbac::plot {

// How Series::lo / hi are drawn on a line panel.
enum class Bounds {
  kNone,       // not drawn
  kBand,       // a semi-transparent fill in the line's colour between lo and hi
  kErrorBars,  // a whisker from lo to hi at each point
};

struct Series {
  std::string label;         // legend entry ("" = no legend entry)
  std::vector<double> x, y;  // kLines: the points (same length); kBars: y per category (x unused)
  std::vector<double> lo, hi;  // empty, or one per y: band / error bar / bar interval
};

struct Panel {
  enum class Kind { kLines, kBars, kHeatmap };
  Kind kind = Kind::kLines;
  std::string title, x_label, y_label;
  std::vector<Series> series;  // kLines, kBars
  Bounds bounds = Bounds::kBand;  // kLines
  bool step = false;  // kLines: draw as a step function, each value held until the next x
  bool log_x = false;  // kLines: logarithmic x axis (points with x <= 0 are not drawn)
  std::vector<std::string> categories;  // kBars: one group per category, one bar per series
  // kHeatmap: counts on a rows x cols grid, row-major, row 0 at y_min (the bottom), column 0 at
  // x_min; drawn with a colour bar. The extents must be finite with x_min < x_max, y_min < y_max.
  std::vector<double> grid;
  int rows = 0, cols = 0;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
};

struct Figure {
  std::string path;    // the PNG to write; its folder must exist
  std::string title;   // may hold several lines (\n): the first in bold, larger
  std::string footer;  // small text at the bottom (machine, settings); may be ""
  int width_px = 1200, height_px = 800;  // the PNG's exact size, each in [64, 16384]
  std::vector<Panel> panels;  // side by side, equal widths
};

// Draws every figure with one python process, then checks that each file is a PNG of the
// requested size. Throws core::Error(kIo): "cannot draw figures: matplotlib for <interpreter>
// not found; install ..." when the interpreter cannot be started or cannot import matplotlib,
// and "cannot draw <path>: <reason>" for any other failure. Figures written before a failure
// stay on disk. Nothing happens for an empty list.
void WriteFigures(const std::vector<Figure>& figures);

// The interpreter WriteFigures uses: $PBAC_PYTHON if set and non-empty, else /usr/bin/python3
// if it exists (Debian's, which python3-matplotlib installs into, even when a pyenv or venv
// python3 comes first on PATH), else python3 from PATH.
std::string PythonInterpreter();

// Whether PythonInterpreter() starts and imports matplotlib (runs it once; not cached, so a
// changed $PBAC_PYTHON is seen). For tests, and for callers that only warn without figures.
bool CanDrawFigures();

}  // namespace pbac::plot
