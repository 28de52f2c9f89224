#include "report/run_data.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>

#include <fmt/format.h>

#include "core/error.h"
#include "report/statistics.h"

namespace pbac::report {
namespace {

// A configuration without what differs between seeds of one experiment (RunData::group_config).
nlohmann::json GroupConfig(nlohmann::json config) {
  if (config.contains("system") && config["system"].is_object()) {
    config["system"].erase("seed");
    config["system"].erase("threads");
  }
  config.erase("logging");
  return config;
}

namespace fs = std::filesystem;

nlohmann::json ReadJsonFile(const fs::path& path) {
  std::ifstream in(path);
  if (!in) core::Fail(core::ErrorKind::kInputData, "{}: cannot read it", path.string());
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) core::Fail(core::ErrorKind::kInputData, "{}: not valid JSON", path.string());
  return j;
}

template <typename T>
T Get(const nlohmann::json& j, const char* section, const char* key, const fs::path& file) {
  if (!j.contains(section) || !j[section].is_object() || !j[section].contains(key)) {
    core::Fail(core::ErrorKind::kInputData, "{}: no {}.{} in its config", file.string(), section, key);
  }
  try {
    return j[section][key].get<T>();
  } catch (const nlohmann::json::exception&) {
    core::Fail(core::ErrorKind::kInputData, "{}: {}.{} = {} has the wrong type", file.string(),
               section, key, j[section][key].dump());
  }
}

double ParseNumber(std::string_view text, const fs::path& file, int64_t line, const char* what) {
  if (text == "nan" || text == "-nan" || text == "inf" || text == "-inf") {
    core::Fail(core::ErrorKind::kNumerical, "{}:{}: the {} is {}: the run diverged", file.string(),
               line, what, text);
  }
  double value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(value)) {
    core::Fail(core::ErrorKind::kInputData, "{}:{}: the {} \"{}\" is not a number", file.string(),
               line, what, text);
  }
  return value;
}

// A diagnostics value: a number, or null / "nan" / "inf" / "-inf" (how run files write
// non-finite values) as NaN.
double DiagnosticValue(const nlohmann::json& line, const char* key, const fs::path& file,
                       int64_t number) {
  if (!line.contains(key)) {
    core::Fail(core::ErrorKind::kInputData, "{}:{}: no \"{}\"", file.string(), number, key);
  }
  const nlohmann::json& v = line[key];
  if (v.is_number()) return v.get<double>();
  if (v.is_null() || (v.is_string() && (v == "nan" || v == "inf" || v == "-inf"))) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  core::Fail(core::ErrorKind::kInputData, "{}:{}: \"{}\" = {} is not a number", file.string(),
             number, key, v.dump());
}

RunDiagnostics ReadDiagnostics(const fs::path& path) {
  RunDiagnostics d;
  std::ifstream in(path);
  if (!in) core::Fail(core::ErrorKind::kInputData, "{}: cannot read it", path.string());
  d.present = true;
  int cells_per_axis = 0;
  std::string text;
  for (int64_t number = 1; std::getline(in, text); ++number) {
    const nlohmann::json line = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (!line.is_object()) {
      core::Fail(core::ErrorKind::kInputData, "{}:{}: not a JSON object", path.string(), number);
    }
    if (number == 1) {
      if (!line.contains("schema") || !line["schema"].is_object() ||
          !line["schema"].contains("coverage")) {
        core::Fail(core::ErrorKind::kInputData, "{}:1: expected the schema line", path.string());
      }
      d.coverage = line["schema"]["coverage"];
      if (!d.coverage.is_null()) {
        const nlohmann::json& c = d.coverage;
        const auto axis_ok = [](const nlohmann::json& a) {
          return a.is_object() && a.contains("label") && a["label"].is_string() &&
                 a.contains("min") && a["min"].is_number() && a.contains("max") &&
                 a["max"].is_number() && a["min"].get<double>() < a["max"].get<double>();
        };
        if (!c.is_object() || !c.contains("x") || !axis_ok(c["x"]) || !c.contains("y") ||
            !axis_ok(c["y"]) || !c.contains("cells_per_axis") ||
            !c["cells_per_axis"].is_number_integer() || c["cells_per_axis"].get<int>() < 1) {
          core::Fail(core::ErrorKind::kInputData, "{}:1: malformed coverage projection {}",
                     path.string(), c.dump());
        }
        cells_per_axis = c["cells_per_axis"].get<int>();
      }
      continue;
    }
    const double step = DiagnosticValue(line, "step", path, number);
    if (!std::isfinite(step) || (!d.steps.empty() && step <= d.steps.back())) {
      core::Fail(core::ErrorKind::kInputData, "{}:{}: step {} does not follow step {}",
                 path.string(), number, line["step"].dump(), d.steps.empty() ? -1.0 : d.steps.back());
    }
    d.steps.push_back(step);
    d.critic_std_probe.push_back(DiagnosticValue(line, "critic_std_probe", path, number));
    d.critic_std_batch.push_back(DiagnosticValue(line, "critic_std_batch", path, number));
    d.head_std_probe.push_back(DiagnosticValue(line, "head_std_probe", path, number));
    d.episodes.push_back(DiagnosticValue(line, "episodes", path, number));
    d.rewarded_episodes.push_back(DiagnosticValue(line, "rewarded_episodes", path, number));
    d.rewarded_episode_share.push_back(DiagnosticValue(line, "rewarded_episode_share", path, number));
    if (cells_per_axis == 0) {
      d.coverage_cells.push_back(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    d.coverage_cells.push_back(DiagnosticValue(line, "coverage_cells", path, number));
    if (!line.contains("cells") || !line["cells"].is_array()) {
      core::Fail(core::ErrorKind::kInputData, "{}:{}: no \"cells\" array", path.string(), number);
    }
    std::vector<CoverageCell>& cells = d.cells.emplace_back();
    for (const nlohmann::json& c : line["cells"]) {
      if (!c.is_array() || c.size() != 3 || !c[0].is_number_integer() ||
          !c[1].is_number_integer() || !c[2].is_number_integer() || c[0].get<int>() < 0 ||
          c[0].get<int>() >= cells_per_axis || c[1].get<int>() < 0 ||
          c[1].get<int>() >= cells_per_axis || c[2].get<int64_t>() < 1) {
        core::Fail(core::ErrorKind::kInputData,
                   "{}:{}: cell {} is not [x, y, visits] with x, y in [0, {}) and visits >= 1",
                   path.string(), number, c.dump(), cells_per_axis);
      }
      cells.push_back({c[0].get<int>(), c[1].get<int>(), c[2].get<int64_t>()});
    }
    if (static_cast<double>(cells.size()) != d.coverage_cells.back()) {
      core::Fail(core::ErrorKind::kInputData, "{}:{}: coverage_cells = {} but {} cells are listed",
                 path.string(), number, d.coverage_cells.back(), cells.size());
    }
  }
  return d;
}

}  // namespace

void FillDefaultKeys(RunData& run, const nlohmann::json& defaults) {
  if (!defaults.is_object()) return;
  const nlohmann::json grouped = GroupConfig(defaults);
  for (const auto& [section, keys] : grouped.items()) {
    if (!keys.is_object()) continue;
    nlohmann::json& have = run.group_config[section];
    if (!have.is_object()) continue;  // a malformed section stays as it is (and groups apart)
    for (const auto& [key, value] : keys.items()) {
      if (!have.contains(key)) have[key] = value;
    }
  }
}

std::vector<fs::path> FindRunFolders(const std::vector<fs::path>& roots) {
  // Keyed by the canonical path (a folder reached twice is one run), kept as found (the report
  // names folders as the user gave them, not by absolute paths of this machine).
  std::map<fs::path, fs::path> found;
  const auto add = [&](const fs::path& dir) { found.emplace(fs::weakly_canonical(dir), dir.lexically_normal()); };
  for (const fs::path& root : roots) {
    std::error_code ec;
    if (!fs::is_directory(root, ec)) {
      core::Fail(core::ErrorKind::kUsage, "{} is not a folder (expected run or sweep folders)",
                 root.string());
    }
    if (fs::exists(root / "config.json")) {
      add(root);
      continue;
    }
    fs::recursive_directory_iterator it(root, fs::directory_options::skip_permission_denied, ec), end;
    for (; it != end; it.increment(ec)) {
      if (ec) break;
      if (!it->is_directory(ec)) continue;
      const std::string name = it->path().filename().string();
      if (name == "checkpoints" || name == "logs") {
        it.disable_recursion_pending();
        continue;
      }
      if (fs::exists(it->path() / "config.json")) {
        add(it->path());
        it.disable_recursion_pending();
      }
    }
  }
  std::vector<fs::path> dirs;
  for (const auto& [canonical, as_found] : found) dirs.push_back(as_found);
  return dirs;
}

RunData ReadRun(const fs::path& dir) {
  RunData r;
  r.dir = dir;
  const fs::path config_path = dir / "config.json";
  const nlohmann::json file = ReadJsonFile(config_path);
  if (!file.is_object() || !file.contains("config") || !file["config"].is_object()) {
    core::Fail(core::ErrorKind::kInputData, "{}: not a pbac run config (no \"config\" object)",
               config_path.string());
  }
  r.config = file["config"];
  r.env = Get<std::string>(r.config, "env", "name", config_path);
  r.algo = Get<std::string>(r.config, "model", "name", config_path);
  r.seed = Get<int64_t>(r.config, "system", "seed", config_path);
  r.max_steps = Get<int64_t>(r.config, "training", "max_steps", config_path);
  // A folder in the standard layout ({env}/{algo}/seed_NNN/{run_id}) must hold what its path says:
  // a moved or copied folder would otherwise be compared under another task's name.
  const fs::path seed_dir = fs::absolute(dir).lexically_normal().parent_path();
  if (seed_dir.filename().string().starts_with("seed_")) {
    const std::string path_algo = seed_dir.parent_path().filename().string();
    const std::string path_env = seed_dir.parent_path().parent_path().filename().string();
    const std::string path_seed = fmt::format("seed_{:03d}", r.seed);
    if (path_env != r.env || path_algo != r.algo || seed_dir.filename().string() != path_seed) {
      core::Fail(core::ErrorKind::kInputData,
                 "run folder {} is filed under {}/{}/{} but its config.json is task {}, algorithm "
                 "{}, seed {}: move it back or report it from its own folder",
                 dir.string(), path_env, path_algo, seed_dir.filename().string(), r.env, r.algo, r.seed);
    }
  }
  if (r.config.contains("logging") && r.config["logging"].is_object() &&
      r.config["logging"].contains("label") && r.config["logging"]["label"].is_string()) {
    r.label = r.config["logging"]["label"].get<std::string>();
  }
  r.group_config = GroupConfig(r.config);

  const fs::path eval_path = dir / "eval.csv";
  std::ifstream in(eval_path);
  if (!in) core::Fail(core::ErrorKind::kInputData, "{}: cannot read it", eval_path.string());
  std::string line;
  int64_t number = 0;
  std::vector<double> returns, successes;  // of the evaluation being read
  bool success_column = false;
  const auto close_evaluation = [&] {
    if (returns.empty()) return;
    r.eval_means.push_back(Mean(returns));
    r.eval_mins.push_back(*std::min_element(returns.begin(), returns.end()));
    r.eval_maxs.push_back(*std::max_element(returns.begin(), returns.end()));
    if (success_column) r.eval_success.push_back(Mean(successes));
    returns.clear();
    successes.clear();
  };
  while (std::getline(in, line)) {
    ++number;
    if (number == 1) {
      success_column = line == "step,episode,return,length,success";
      if (line != "step,episode,return,length" && !success_column) {
        core::Fail(core::ErrorKind::kInputData, "{}:1: expected the header step,episode,return,length "
                   "(or step,episode,return,length,success)", eval_path.string());
      }
      continue;
    }
    std::vector<std::string_view> fields;
    std::string_view rest(line);
    for (size_t comma; (comma = rest.find(',')) != std::string_view::npos; rest.remove_prefix(comma + 1)) {
      fields.push_back(rest.substr(0, comma));
    }
    fields.push_back(rest);
    const size_t expected_fields = success_column ? 5 : 4;
    if (fields.size() != expected_fields) {
      core::Fail(core::ErrorKind::kInputData, "{}:{}: expected {} fields ({}), found {}",
                 eval_path.string(), number, expected_fields,
                 success_column ? "step,episode,return,length,success" : "step,episode,return,length",
                 fields.size());
    }
    const double step = ParseNumber(fields[0], eval_path, number, "step");
    const double ret = ParseNumber(fields[2], eval_path, number, "return");
    if (success_column && fields[4] != "0" && fields[4] != "1") {
      core::Fail(core::ErrorKind::kInputData, "{}:{}: the success \"{}\" is not 0 or 1",
                 eval_path.string(), number, fields[4]);
    }
    if (r.eval_steps.empty() || step != r.eval_steps.back()) {
      if (!r.eval_steps.empty() && step < r.eval_steps.back()) {
        core::Fail(core::ErrorKind::kInputData, "{}:{}: step {} comes after step {}",
                   eval_path.string(), number, step, r.eval_steps.back());
      }
      close_evaluation();
      r.eval_steps.push_back(step);
    }
    returns.push_back(ret);
    if (success_column) successes.push_back(fields[4] == "1" ? 1.0 : 0.0);
  }
  close_evaluation();
  if (r.eval_steps.empty()) {
    core::Fail(core::ErrorKind::kInputData, "run {} has no evaluations (eval.csv has no rows)",
               dir.string());
  }
  if (fs::exists(dir / "diagnostics.jsonl")) r.diagnostics = ReadDiagnostics(dir / "diagnostics.jsonl");
  if (fs::exists(dir / "summary.json")) {
    const nlohmann::json summary = ReadJsonFile(dir / "summary.json");
    if (!summary.is_object() || !summary.contains("env_steps")) {
      core::Fail(core::ErrorKind::kInputData, "{}: not a pbac run summary (no env_steps)",
                 (dir / "summary.json").string());
    }
    r.finished = true;
    r.stopped_solved = summary.contains("stopped") && summary["stopped"] == "solved";
  }
  return r;
}

void CopyRunSummaryFiles(const fs::path& dir, const fs::path& dest) {
  std::error_code ec;
  fs::create_directories(dest, ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot create {}: {}", dest.string(), ec.message());
  for (const char* name : {"config.json", "eval.csv", "summary.json", "diagnostics.jsonl"}) {
    if (!fs::exists(dir / name)) continue;
    fs::copy_file(dir / name, dest / name, fs::copy_options::overwrite_existing, ec);
    if (ec) {
      core::Fail(core::ErrorKind::kIo, "cannot copy {} to {}: {}", (dir / name).string(),
                 dest.string(), ec.message());
    }
  }
}

}  // namespace pbac::report
