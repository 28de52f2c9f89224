#include "bench/plot_png.h"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <utility>

#include "core/error.h"

namespace pbac::bench {
namespace {

constexpr double kPanelWidth = 720, kPanelHeight = 440, kTitleLine = 24, kFooter = 26;
constexpr double kLeft = 84, kRight = 24, kTop = 40, kBottom = 58;

struct Rgb {
  double r, g, b;
};
constexpr Rgb kPalette[] = {{0.12, 0.47, 0.71}, {1.00, 0.50, 0.05}, {0.17, 0.63, 0.17},
                            {0.84, 0.15, 0.16}, {0.58, 0.40, 0.74}, {0.55, 0.34, 0.29},
                            {0.89, 0.47, 0.76}, {0.50, 0.50, 0.50}};

// A "nice" tick step (1, 2 or 5 x 10^k) giving about `target` ticks over `range`.
double NiceStep(double range, int target) {
  const double raw = range / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * mag;
}

std::string FormatNumber(double v) {
  char buf[32];
  const double a = std::fabs(v);
  if (a >= 1e6) {
    std::snprintf(buf, sizeof buf, "%.3gM", v / 1e6);
  } else if (a >= 1e4) {
    std::snprintf(buf, sizeof buf, "%.4gk", v / 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "%.4g", v);
  }
  return buf;
}

// Draws s with its box aligned at (x, y) (align 0 = left/top, 1 = right/bottom), shrunk to
// max_width pixels when wider.
void Text(cairo_t* cr, double x, double y, const std::string& s, double size, double align_x,
          double align_y, bool bold = false, double angle = 0, double max_width = 1e9) {
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL,
                         bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  if (e.width > max_width) {
    cairo_set_font_size(cr, size * max_width / e.width);
    cairo_text_extents(cr, s.c_str(), &e);
  }
  cairo_save(cr);
  cairo_translate(cr, x, y);
  cairo_rotate(cr, angle);
  cairo_move_to(cr, -e.x_bearing - e.width * align_x, -e.y_bearing - e.height * align_y);
  cairo_show_text(cr, s.c_str());
  cairo_restore(cr);
}

void DrawPanel(cairo_t* cr, const PlotPanel& panel, double ox, double oy) {
  const double px = ox + kLeft, py = oy + kTop;
  const double pw = kPanelWidth - kLeft - kRight, ph = kPanelHeight - kTop - kBottom;
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo, y_hi = 0;
  std::vector<double> xs;
  for (const PlotSeries& s : panel.series) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x_lo = std::min(x_lo, s.x[i]);
      x_hi = std::max(x_hi, s.x[i]);
      y_hi = std::max(y_hi, i < s.y_max.size() && std::isfinite(s.y_max[i]) ? s.y_max[i] : s.y[i]);
      xs.push_back(s.x[i]);
    }
  }
  if (xs.empty()) x_lo = 0, x_hi = 1;
  if (x_hi - x_lo <= 0) x_lo -= 1, x_hi += 1;
  const double x_pad = 0.05 * (x_hi - x_lo);
  x_lo -= x_pad;
  x_hi += x_pad;
  if (y_hi <= 0) y_hi = 1;
  const double y_step = NiceStep(y_hi * 1.08, 6);
  const double y_top = std::ceil(y_hi * 1.08 / y_step) * y_step;
  auto X = [&](double x) { return px + (x - x_lo) / (x_hi - x_lo) * pw; };
  auto Y = [&](double y) { return py + ph - y / y_top * ph; };

  // Title, frame, grid and ticks.
  cairo_set_source_rgb(cr, 0, 0, 0);
  Text(cr, px + pw / 2, oy + 12, panel.title, 15, 0.5, 0, true, 0, pw);
  cairo_set_line_width(cr, 1);
  for (double y = 0; y <= y_top + y_step / 2; y += y_step) {
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    cairo_move_to(cr, px, std::round(Y(y)) + 0.5);
    cairo_line_to(cr, px + pw, std::round(Y(y)) + 0.5);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    Text(cr, px - 8, Y(y), FormatNumber(y), 12, 1, 0.5);
  }
  std::sort(xs.begin(), xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
  if (xs.size() > 12) {  // too many distinct values: regular ticks instead
    xs.clear();
    const double step = NiceStep(x_hi - x_lo, 8);
    for (double x = std::ceil(x_lo / step) * step; x <= x_hi; x += step) xs.push_back(x);
  }
  for (double x : xs) {
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    cairo_move_to(cr, std::round(X(x)) + 0.5, py);
    cairo_line_to(cr, std::round(X(x)) + 0.5, py + ph);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_move_to(cr, std::round(X(x)) + 0.5, py + ph);
    cairo_line_to(cr, std::round(X(x)) + 0.5, py + ph + 5);
    cairo_stroke(cr);
    Text(cr, X(x), py + ph + 9, FormatNumber(x), 12, 0.5, 0);
  }
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_rectangle(cr, px + 0.5, py + 0.5, pw, ph);
  cairo_stroke(cr);
  Text(cr, px + pw / 2, py + ph + 32, panel.x_label, 13, 0.5, 0);
  Text(cr, ox + 14, py + ph / 2, panel.y_label, 13, 0.5, 0, false, -M_PI / 2);

  // Series: min..max bars, lines, points; then the legend.
  for (size_t k = 0; k < panel.series.size(); ++k) {
    const PlotSeries& s = panel.series[k];
    const Rgb c = kPalette[k % std::size(kPalette)];
    cairo_set_source_rgb(cr, c.r, c.g, c.b);
    cairo_set_line_width(cr, 1.5);
    for (size_t i = 0; i < s.x.size() && i < s.y_min.size() && i < s.y_max.size(); ++i) {
      if (!std::isfinite(s.y_min[i]) || !std::isfinite(s.y_max[i])) continue;
      cairo_move_to(cr, X(s.x[i]), Y(s.y_min[i]));
      cairo_line_to(cr, X(s.x[i]), Y(s.y_max[i]));
      for (double yy : {s.y_min[i], s.y_max[i]}) {
        cairo_move_to(cr, X(s.x[i]) - 4, Y(yy));
        cairo_line_to(cr, X(s.x[i]) + 4, Y(yy));
      }
      cairo_stroke(cr);
    }
    cairo_set_line_width(cr, 2.2);
    bool started = false;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      if (started) {
        cairo_line_to(cr, X(s.x[i]), Y(s.y[i]));
      } else {
        cairo_move_to(cr, X(s.x[i]), Y(s.y[i]));
        started = true;
      }
    }
    cairo_stroke(cr);
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      cairo_arc(cr, X(s.x[i]), Y(s.y[i]), 4.5, 0, 2 * M_PI);
      cairo_fill(cr);
    }
  }
  if (panel.series.size() > 1 || (!panel.series.empty() && !panel.series[0].label.empty())) {
    // The corner whose legend box covers the fewest points and line ends.
    const double row = 18, box_w = 176, box_h = row * static_cast<double>(panel.series.size()) + 6;
    double lx = px + pw - 180, ly = py + 10;
    int least = std::numeric_limits<int>::max();
    for (auto [cx, cy] : {std::pair{px + pw - 180, py + 10}, std::pair{px + 14, py + 10},
                          std::pair{px + pw - 180, py + ph - box_h - 6},
                          std::pair{px + 14, py + ph - box_h - 6}}) {
      int covered = 0;
      for (const PlotSeries& s : panel.series) {
        for (size_t i = 0; i < s.x.size(); ++i) {
          const double x = X(s.x[i]), y = Y(s.y[i]);
          covered += x > cx - 16 && x < cx + box_w + 10 && y > cy - 14 && y < cy + box_h + 10;
        }
      }
      if (covered < least) least = covered, lx = cx, ly = cy;
    }
    cairo_set_source_rgba(cr, 1, 1, 1, 0.85);
    cairo_rectangle(cr, lx - 6, ly - 4, box_w, box_h);
    cairo_fill(cr);
    for (size_t k = 0; k < panel.series.size(); ++k) {
      const Rgb c = kPalette[k % std::size(kPalette)];
      const double y = ly + row * static_cast<double>(k) + row / 2 - 2;
      cairo_set_source_rgb(cr, c.r, c.g, c.b);
      cairo_set_line_width(cr, 2.2);
      cairo_move_to(cr, lx, y);
      cairo_line_to(cr, lx + 22, y);
      cairo_stroke(cr);
      cairo_set_source_rgb(cr, 0, 0, 0);
      Text(cr, lx + 28, y, panel.series[k].label, 12, 0, 0.5);
    }
  }
}

}  // namespace

void WritePlotPng(const std::string& path, const std::string& title,
                  const std::vector<PlotPanel>& panels, const std::string& footer) {
  const int n = std::max<int>(1, static_cast<int>(panels.size()));
  std::vector<std::string> title_lines;
  for (size_t start = 0; start <= title.size();) {
    const size_t end = std::min(title.find('\n', start), title.size());
    title_lines.push_back(title.substr(start, end - start));
    start = end + 1;
  }
  const double header = 12 + kTitleLine * static_cast<double>(title_lines.size());
  const int width = static_cast<int>(kPanelWidth) * n;
  const int height = static_cast<int>(header + kPanelHeight + kFooter);
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
  cairo_t* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_set_source_rgb(cr, 0, 0, 0);
  for (size_t i = 0; i < title_lines.size(); ++i) {
    Text(cr, width / 2.0, 10 + kTitleLine * static_cast<double>(i), title_lines[i],
         i == 0 ? 17 : 13, 0.5, 0, i == 0, 0, width - 20);
  }
  for (size_t i = 0; i < panels.size(); ++i) {
    DrawPanel(cr, panels[i], kPanelWidth * static_cast<double>(i), header);
  }
  if (!footer.empty()) {
    cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
    Text(cr, 10, height - 8, footer, 11, 0, 1, false, 0, width - 20);
  }
  cairo_destroy(cr);
  const cairo_status_t status = cairo_surface_write_to_png(surface, path.c_str());
  cairo_surface_destroy(surface);
  if (status != CAIRO_STATUS_SUCCESS) {
    core::Fail(core::ErrorKind::kIo, "cannot write {}: {}", path, cairo_status_to_string(status));
  }
}

}  // namespace pbac::bench
