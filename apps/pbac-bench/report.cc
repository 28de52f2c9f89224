#include "apps/pbac-bench/report.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <fmt/format.h>

#include "agents/train/trainer.h"
#include "agents/update_phases.h"
#include "core/error.h"
#include "plot/plot.h"

namespace pbac::app {
namespace {

using nlohmann::json;

std::string Scalar(const json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_integer() || v.is_number_unsigned()) return v.dump();
  if (v.is_number_float()) return fmt::format("{:.6g}", v.get<double>());
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  return v.dump();
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

// Flattens nested objects: {"a": {"b": 1}} -> a_b = 1; phases -> phase_<name>_ms.
void Flatten(const json& v, const std::string& prefix, std::vector<std::pair<std::string, std::string>>& out) {
  for (const auto& [key, value] : v.items()) {
    std::string name = prefix.empty() ? key : prefix + "_" + key;
    if (prefix.empty() && (key == "phases" || key == "floor_phases") && value.is_object()) {
      const std::string p = key == "phases" ? "phase_" : "floor_phase_";
      for (const auto& [phase, ms] : value.items()) out.push_back({p + phase + "_ms", Scalar(ms)});
    } else if (value.is_object()) {
      Flatten(value, name, out);
    } else {
      out.push_back({name, Scalar(value)});
    }
  }
}

std::string Number(double v) {
  return std::fabs(v) >= 100 ? fmt::format("{:.0f}", v) : fmt::format("{:.3g}", v);
}

std::string Rate(const json& stat) {
  if (!stat.is_object()) return "n/a";
  return fmt::format("{} [{}, {}]", Number(stat["median"].get<double>()),
                     Number(stat["min"].get<double>()), Number(stat["max"].get<double>()));
}

// A share of the FMA peak as a percentage ("64.2 %"), "--" without one (no vector ISA).
std::string Share(const json& stat) {
  if (stat.is_null()) return "--";
  return fmt::format("{:.1f} %", 100 * stat["median"].get<double>());
}

std::string Ratio(const json& stat) {
  if (!stat.is_object()) return "n/a";
  return fmt::format("{:.3f} [{:.3f}, {:.3f}]", stat["median"].get<double>(),
                     stat["min"].get<double>(), stat["max"].get<double>());
}

std::string Label(const std::string& key) {
  static const std::map<std::string, std::string> labels = {
      {"num_critics", "num_critics (K)"}, {"batch_size", "batch size"}, {"width", "hidden width"},
      {"num_envs", "num_envs"},           {"threads", "threads"},
      {"updates_per_step", "updates per step"}};
  const auto it = labels.find(key);
  return it == labels.end() ? key : it->second;
}

// The phases in the order the code runs them (JSON objects sort their keys).
std::vector<std::string> PhaseNames(const json& phases) {
  std::vector<std::string> names;
  auto add = [&](const auto& order) {
    for (const char* name : order) {
      if (phases.contains(name)) names.push_back(name);
    }
  };
  add(agents::kUpdatePhaseNames);
  add(train::kTrainPhaseNames);
  add(std::array{"vecenv_step", "raw_step"});
  for (const auto& [name, ms] : phases.items()) {
    if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
  }
  return names;
}

}  // namespace

const char* ThroughputKey(const std::string& bench) {
  return bench == "update" ? "updates_per_s" : "env_steps_per_s";
}

std::string MachineText(const json& m) {
  std::string kernels;
  if (m.contains("kernels")) {
    for (const auto& [family, isa] : m["kernels"].items()) {
      kernels += fmt::format("{}{} {}", kernels.empty() ? "" : "; ", family, isa.get<std::string>());
    }
  }
  return fmt::format(
      "machine: {}, {} hardware threads, {} thread(s) used, isa {}\n"
      "         kernels: {}\n"
      "         {}, GEMM {}, {}, {}\n"
      "         build {} [{}]\n",
      m.value("cpu", "?"), m.value("hardware_threads", 0), m.value("threads", 0),
      m.value("isa", "?"), kernels.empty() ? "?" : kernels, m.value("mujoco", "?"),
      m.value("gemm", "?"), m.value("tbb", "?"), m.value("compiler", "?"),
      m.value("build_type", "?"), m.value("build_flags", "?"));
}

std::string TableText(const std::vector<json>& points) {
  if (points.empty()) return "";
  const std::string bench = points[0]["bench"];
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  const std::vector<std::string> phase_names = PhaseNames(points[0]["phases"]);
  if (bench == "env") {
    header = {"env", "num_envs", "threads", "env_steps/s median [min, max]",
              "raw_steps/s median [min, max]", "ratio_to_raw", "ms/step"};
  } else if (bench == "update") {
    header = {"env", "agent", "K", "batch", "width", "threads", "updates/s median [min, max]",
              "floor updates/s", "ratio_to_floor", "GFLOP/s", "share_of_peak", "floor_share"};
    for (const auto& p : phase_names) header.push_back(p + "_ms");
  } else {
    header = {"env", "K", "batch", "width", "num_envs", "threads", "upd/step",
              "env_steps/s median [min, max]", "updates/s"};
    for (const auto& p : phase_names) header.push_back(p + "_%");
  }
  for (const json& pt : points) {
    std::vector<std::string> row;
    if (bench == "env") {
      row = {pt["env"], Scalar(pt["num_envs"]), Scalar(pt["threads"]),
             Rate(pt["env_steps_per_s"]), Rate(pt["raw_steps_per_s"]), Ratio(pt["ratio_to_raw"]),
             fmt::format("{:.4f}", pt["phases"]["vecenv_step"].get<double>())};
    } else if (bench == "update") {
      row = {pt["env"], pt["agent"], Scalar(pt["num_critics"]), Scalar(pt["batch_size"]),
             Scalar(pt["width"]), Scalar(pt["threads"]), Rate(pt["updates_per_s"]),
             Number(pt["floor_updates_per_s"]["median"].get<double>()),
             Ratio(pt["ratio_to_floor"]), Number(pt["gflops"]["median"].get<double>()),
             Share(pt["share_of_peak"]), Share(pt["floor_share_of_peak"])};
      for (const auto& p : phase_names) {
        row.push_back(fmt::format("{:.3f}", pt["phases"][p].get<double>()));
      }
    } else {
      row = {pt["env"], Scalar(pt["num_critics"]), Scalar(pt["batch_size"]), Scalar(pt["width"]),
             Scalar(pt["num_envs"]), Scalar(pt["threads"]), Scalar(pt["updates_per_step"]),
             Rate(pt["env_steps_per_s"]),
             Number(pt["updates_per_s"]["median"].get<double>())};
      for (const auto& p : phase_names) {
        row.push_back(fmt::format("{:.1f}", 100 * pt["phase_share"][p].get<double>()));
      }
    }
    rows.push_back(row);
  }
  std::vector<size_t> width(header.size());
  for (size_t c = 0; c < header.size(); ++c) {
    width[c] = header[c].size();
    for (const auto& r : rows) width[c] = std::max(width[c], r[c].size());
  }
  std::string out;
  auto line = [&](const std::vector<std::string>& cells) {
    for (size_t c = 0; c < cells.size(); ++c) {
      out += c < 2 ? fmt::format("{:<{}}", cells[c], width[c]) : fmt::format("{:>{}}", cells[c], width[c]);
      out += c + 1 < cells.size() ? "  " : "\n";
    }
  };
  line(header);
  for (const auto& r : rows) line(r);
  for (const json& pt : points) {
    if (pt.contains("ratio_to_raw_note")) {
      out += "note: " + pt["ratio_to_raw_note"].get<std::string>() + "\n";
      break;
    }
  }
  if (bench == "update") {
    out += "phases: ms per update (median over repetitions); floor = the GEMMs alone, same shapes\n";
    std::string peaks;
    for (const auto& [isa, gflops] : points[0]["peak_gflops"].items()) {
      peaks += fmt::format("{}{} {:.0f}", peaks.empty() ? "" : ", ", isa, gflops.get<double>());
    }
    if (!peaks.empty()) {
      out += "GFLOP/s: the floor's GEMM flops per update at each rate; share = of the best measured "
             "FMA peak (" + peaks + " GFLOP/s on the row's first thread count)\n";
    }
    for (const json& pt : points) {
      if (!pt.contains("thread_model")) continue;
      const json& model = pt["thread_model"];
      out += fmt::format(
          "\nthread model, {} {} (K {}, batch {}): one-thread trace, each parallel region list-"
          "scheduled; serial share {:.1f} %, {:.0f} regions per update, at most {} chunks in one\n",
          pt["env"].get<std::string>(), pt["agent"].get<std::string>(), Scalar(pt["num_critics"]),
          Scalar(pt["batch_size"]), 100 * model["serial_share"].get<double>(),
          model["regions_per_update"].get<double>(), model["max_chunks_per_region"].get<int>());
      out += "threads  predicted updates/s  speed-up  efficiency\n";
      for (const json& p : model["points"]) {
        out += fmt::format("{:>7}  {:>19.1f}  {:>8.2f}  {:>10.2f}\n", p["threads"].get<int>(),
                           p["updates_per_s"].get<double>(), p["speedup"].get<double>(),
                           p["efficiency"].get<double>());
      }
    }
  } else if (bench == "train") {
    out += "phases: % of the wall time of a run (median over repetitions)\n";
  }
  return out;
}

std::string CsvText(const std::vector<json>& points) {
  // The point's identity first, then every other key (sorted, as JSON objects are).
  std::vector<std::string> columns = {"bench", "env", "agent", "num_critics", "batch_size", "width",
                                      "num_envs", "threads", "updates_per_step"};
  std::set<std::string> seen(columns.begin(), columns.end());
  std::vector<std::map<std::string, std::string>> rows;
  for (const json& pt : points) {
    std::vector<std::pair<std::string, std::string>> flat;
    Flatten(pt, "", flat);
    std::map<std::string, std::string> row;
    for (auto& [k, v] : flat) {
      if (seen.insert(k).second) columns.push_back(k);
      row[k] = v;
    }
    rows.push_back(std::move(row));
  }
  std::string out;
  for (size_t c = 0; c < columns.size(); ++c) out += CsvField(columns[c]) + (c + 1 < columns.size() ? "," : "\n");
  for (const auto& row : rows) {
    for (size_t c = 0; c < columns.size(); ++c) {
      const auto it = row.find(columns[c]);
      out += CsvField(it == row.end() ? "" : it->second) + (c + 1 < columns.size() ? "," : "\n");
    }
  }
  return out;
}

namespace {

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) core::Fail(core::ErrorKind::kIo, "cannot write {}", path.string());
}

// One panel: throughput against `x_key`, one series per combination of the other swept keys.
plot::Panel Panel(const std::vector<json>& points, const std::string& x_key,
                  const std::vector<std::string>& swept) {
  const std::string bench = points[0]["bench"];
  const std::string y_key = ThroughputKey(bench);
  plot::Panel panel;
  panel.bounds = plot::Bounds::kErrorBars;
  panel.x_label = Label(x_key);
  panel.y_label = bench == "update" ? "updates/s (median, bars: min..max)"
                                    : "env steps/s (median, bars: min..max)";
  panel.title = (bench == "update" ? "updates/s" : "env steps/s") + std::string(" against ") + Label(x_key);
  std::vector<std::string> order;
  std::map<std::string, plot::Series> series;
  for (const json& pt : points) {
    std::string label;
    for (const auto& k : swept) {
      if (k == x_key) continue;
      label += (label.empty() ? "" : ", ") + k + "=" + Scalar(pt[k]);
    }
    if (!series.count(label)) order.push_back(label);
    plot::Series& s = series[label];
    s.label = label;
    s.x.push_back(pt[x_key].get<double>());
    s.y.push_back(pt[y_key]["median"].get<double>());
    s.lo.push_back(pt[y_key]["min"].get<double>());
    s.hi.push_back(pt[y_key]["max"].get<double>());
  }
  for (const auto& label : order) panel.series.push_back(series[label]);
  return panel;
}

}  // namespace

void WriteSweepFiles(const std::string& dir, const std::vector<json>& points,
                     const std::vector<std::string>& swept) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot create {}: {}", dir, ec.message());
  WriteText(fs::path(dir) / "sweep.json", json(points).dump(2) + "\n");
  WriteText(fs::path(dir) / "sweep.csv", CsvText(points));
  if (points.empty()) return;
  std::vector<std::string> keys = swept;
  if (keys.empty()) keys.push_back("threads");
  plot::Figure figure;
  figure.path = (fs::path(dir) / "sweep.png").string();
  figure.panels = {Panel(points, keys[0], swept)};
  if (keys[0] != "threads" && std::find(keys.begin(), keys.end(), "threads") != keys.end()) {
    figure.panels.push_back(Panel(points, "threads", swept));
  }
  figure.width_px = 780 * static_cast<int>(figure.panels.size());
  figure.height_px = 600;
  const json& p0 = points[0];
  std::string title = fmt::format("pbac-bench sweep --bench {}: {}\n", p0["bench"].get<std::string>(),
                                  p0["env"].get<std::string>());
  std::string fixed;
  for (const char* k : {"agent", "num_critics", "batch_size", "width", "num_envs", "threads",
                        "updates_per_step"}) {
    if (p0[k].is_null() || std::find(swept.begin(), swept.end(), k) != swept.end()) continue;
    fixed += fmt::format("{}{}={}", fixed.empty() ? "" : ", ", k, Scalar(p0[k]));
  }
  figure.title = title + fixed;
  const json& m = p0["machine"];
  figure.footer = fmt::format(
      "{} | {} hw threads | isa {} | {} | GEMM {} | {} | {} {}", m.value("cpu", "?"),
      m.value("hardware_threads", 0), m.value("isa", "?"), m.value("mujoco", "?"),
      m.value("gemm", "?"), m.value("tbb", "?"), m.value("compiler", "?"),
      m.value("build_type", "?"));
  plot::WriteFigures({figure});
}

}  // namespace pbac::app
