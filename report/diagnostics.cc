#include "report/diagnostics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include <fmt/format.h>

namespace pbac::report {
namespace {

using Json = nlohmann::json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The series in the order the tables and figures show them, with their titles; `plotted`: a
// panel of diagnostics_<task>.png.
struct SeriesInfo {
  const char* name;
  const char* title;
  std::vector<double> RunDiagnostics::*values;
  bool plotted;
};
constexpr SeriesInfo kSeries[] = {
    {"rewarded_episode_share", "training episodes paid the sparse reward (share)",
     &RunDiagnostics::rewarded_episode_share, true},
    {"coverage_cells", "visited cells of the coverage grid", &RunDiagnostics::coverage_cells,
     true},
    {"critic_std_probe", "critic disagreement on the probe batch (std of Q)",
     &RunDiagnostics::critic_std_probe, true},
    {"critic_std_batch", "critic disagreement on the training batch (std of Q)",
     &RunDiagnostics::critic_std_batch, false},
    {"head_std_probe", "actor-head disagreement on the probe states (std of a)",
     &RunDiagnostics::head_std_probe, true},
};

Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }
double Value(const Json& v) { return v.is_number() ? v.get<double>() : kNaN; }

size_t IndexOf(const std::vector<double>& steps, double step) {
  return static_cast<size_t>(std::lower_bound(steps.begin(), steps.end(), step) - steps.begin());
}

}  // namespace

Json GroupDiagnostics(const std::vector<const RunData*>& runs,
                      const std::vector<double>& heatmap_steps) {
  if (runs.empty()) return nullptr;
  for (const RunData* r : runs) {
    if (!r->diagnostics.present) return nullptr;
  }
  std::vector<double> steps = runs.front()->diagnostics.steps;
  for (const RunData* r : runs) {
    std::vector<double> common;
    std::set_intersection(steps.begin(), steps.end(), r->diagnostics.steps.begin(),
                          r->diagnostics.steps.end(), std::back_inserter(common));
    steps = std::move(common);
  }
  if (steps.empty()) return nullptr;
  Json series = Json::object(), final_values = Json::object();
  for (const SeriesInfo& info : kSeries) {
    Json mean = Json::array(), lo = Json::array(), hi = Json::array();
    for (double step : steps) {
      double sum = 0, low = kNaN, high = kNaN;
      int n = 0;
      for (const RunData* r : runs) {
        const double v = (r->diagnostics.*info.values)[IndexOf(r->diagnostics.steps, step)];
        if (!std::isfinite(v)) continue;
        sum += v;
        ++n;
        low = n == 1 ? v : std::min(low, v);
        high = n == 1 ? v : std::max(high, v);
      }
      mean.push_back(Number(n > 0 ? sum / n : kNaN));
      lo.push_back(Number(low));
      hi.push_back(Number(high));
    }
    final_values[info.name] = mean.back();
    series[info.name] = {{"mean", mean}, {"lo", lo}, {"hi", hi}};
  }
  Json first_rewarded = Json::array();
  for (const RunData* r : runs) {
    const RunDiagnostics& d = r->diagnostics;
    Json first = nullptr;
    for (size_t i = 0; i < d.steps.size(); ++i) {
      if (d.rewarded_episodes[i] > 0) {
        first = d.steps[i];
        break;
      }
    }
    first_rewarded.push_back(first);
  }
  Json coverage = nullptr;
  const Json& projection = runs.front()->diagnostics.coverage;
  bool same_projection = !projection.is_null();
  for (const RunData* r : runs) same_projection = same_projection && r->diagnostics.coverage == projection;
  if (same_projection) {
    std::vector<double> map_steps;
    for (double wanted : heatmap_steps) {
      const auto it = std::upper_bound(steps.begin(), steps.end(), wanted);
      if (it != steps.begin()) map_steps.push_back(*(it - 1));
    }
    if (heatmap_steps.empty()) map_steps.push_back(steps.back());
    std::sort(map_steps.begin(), map_steps.end());
    map_steps.erase(std::unique(map_steps.begin(), map_steps.end()), map_steps.end());
    const int cells = projection["cells_per_axis"].get<int>();
    Json maps = Json::array();
    for (double step : map_steps) {
      std::vector<int64_t> grid(static_cast<size_t>(cells) * cells, 0);
      for (const RunData* r : runs) {
        for (const CoverageCell& c : r->diagnostics.cells[IndexOf(r->diagnostics.steps, step)]) {
          grid[static_cast<size_t>(c.y) * cells + c.x] += c.visits;
        }
      }
      maps.push_back({{"step", step}, {"grid", grid}});
    }
    coverage = projection;
    coverage["heatmaps"] = std::move(maps);
  }
  return {{"steps", steps},
          {"series", series},
          {"final", final_values},
          {"first_rewarded_step", first_rewarded},
          {"coverage", coverage}};
}

std::string DiagnosticsMarkdown(const Json& report, const std::string& task) {
  std::string md;
  for (const Json& g : report["groups"]) {
    if (g["env"] != task || g["diagnostics"].is_null()) continue;
    const Json& d = g["diagnostics"];
    if (md.empty()) {
      md += "### Exploration diagnostics\n\n";
      md += "Means over seeds at the last evaluation. Rewarded = a training episode with a step "
            "paid the sparse reward (a reward above the task's unpaid level: 0, or -1 for "
            "Meta-World's success - 1); first paid = the first evaluation step by "
            "which a training episode had been paid (median over the seeds that got one); "
            "cells = visited cells of the task's coverage grid; disagreement = std across "
            "critics of Q (probe: the first batch of replay data; batch: the last training "
            "batch) and across actor heads of their mean action.\n\n";
      md += "| algorithm | seeds paid | first paid (median step) | rewarded episodes | cells | "
            "critic std (probe) | critic std (batch) | head std (probe) |\n";
      md += "|---|---|---|---|---|---|---|---|\n";
    }
    std::vector<double> firsts;
    for (const Json& f : d["first_rewarded_step"]) {
      if (!f.is_null()) firsts.push_back(f.get<double>());
    }
    std::sort(firsts.begin(), firsts.end());
    std::string median = "never";
    if (!firsts.empty()) {
      const size_t n = firsts.size();
      median = fmt::format("{:.0f}", n % 2 ? firsts[n / 2] : 0.5 * (firsts[n / 2 - 1] + firsts[n / 2]));
    }
    const auto num = [](const Json& v, const char* format) {
      return v.is_null() ? std::string("n/a") : fmt::format(fmt::runtime(format), v.get<double>());
    };
    const Json& f = d["final"];
    md += fmt::format("| {} | {}/{} | {} | {} | {} | {} | {} | {} |\n", g["label"].get<std::string>(),
                      firsts.size(), d["first_rewarded_step"].size(), median,
                      f["rewarded_episode_share"].is_null()
                          ? std::string("n/a")
                          : fmt::format("{:.1f} %", 100 * f["rewarded_episode_share"].get<double>()),
                      num(f["coverage_cells"], "{:.0f}"),
                      num(f["critic_std_probe"], "{:.3g}"), num(f["critic_std_batch"], "{:.3g}"),
                      num(f["head_std_probe"], "{:.3g}"));
  }
  return md;
}

std::vector<plot::Figure> DiagnosticsFigures(const Json& report, const std::filesystem::path& out,
                                             std::string (*file_safe)(std::string)) {
  std::vector<plot::Figure> figures;
  for (const Json& task_json : report["tasks"]) {
    const std::string task = task_json.get<std::string>();
    std::vector<const SeriesInfo*> plotted;
    std::vector<plot::Panel> panels;
    for (const SeriesInfo& info : kSeries) {
      if (!info.plotted) continue;
      plotted.push_back(&info);
      panels.push_back({.title = info.title, .x_label = "env steps", .y_label = ""});
    }
    std::map<double, std::vector<plot::Panel>> heatmaps;  // step -> one panel per group
    for (const Json& g : report["groups"]) {
      if (g["env"] != task || g["diagnostics"].is_null()) continue;
      const Json& d = g["diagnostics"];
      for (size_t p = 0; p < plotted.size(); ++p) {
        const Json& s = d["series"][plotted[p]->name];
        plot::Series line{.label = g["label"].get<std::string>()};
        for (size_t i = 0; i < d["steps"].size(); ++i) {
          line.x.push_back(d["steps"][i].get<double>());
          line.y.push_back(Value(s["mean"][i]));
          line.lo.push_back(Value(s["lo"][i]));
          line.hi.push_back(Value(s["hi"][i]));
        }
        panels[p].series.push_back(std::move(line));
      }
      const Json& c = d["coverage"];
      if (c.is_null()) continue;
      const int cells = c["cells_per_axis"].get<int>();
      for (const Json& map : c["heatmaps"]) {
        plot::Panel h{.kind = plot::Panel::Kind::kHeatmap,
                      .title = g["label"].get<std::string>(),
                      .x_label = c["x"]["label"].get<std::string>(),
                      .y_label = c["y"]["label"].get<std::string>()};
        for (const Json& v : map["grid"]) {
          const double visits = v.get<double>();
          h.grid.push_back(visits > 0 ? std::log10(visits) : kNaN);  // unvisited cells stay empty
        }
        h.rows = h.cols = cells;
        h.x_min = c["x"]["min"].get<double>();
        h.x_max = c["x"]["max"].get<double>();
        h.y_min = c["y"]["min"].get<double>();
        h.y_max = c["y"]["max"].get<double>();
        heatmaps[map["step"].get<double>()].push_back(std::move(h));
      }
    }
    if (panels.front().series.empty()) continue;
    figures.push_back({.path = (out / fmt::format("diagnostics_{}.png", file_safe(task))).string(),
                       .title = fmt::format("{}: exploration diagnostics\nmean over seeds, shaded: "
                                            "lowest to highest seed", task),
                       .footer = "",
                       .width_px = 2200,
                       .height_px = 650,
                       .panels = std::move(panels)});
    for (auto& [step, maps] : heatmaps) {
      const int width = static_cast<int>(maps.size()) * 520 + 80;
      figures.push_back(
          {.path = (out / fmt::format("coverage_{}_{:.0f}.png", file_safe(task), step)).string(),
           .title = fmt::format("{}: state visitation up to step {:.0f}\nlog10 of training-step "
                                "visits per cell, summed over seeds; blank: never visited",
                                task, step),
           .footer = "",
           .width_px = width,
           .height_px = 560,
           .panels = std::move(maps)});
    }
  }
  return figures;
}

}  // namespace pbac::report
