#include "run/run_resume.h"

#include <algorithm>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>

#include <fmt/format.h>

#include "provenance/provenance.h"
#include "run/run_config.h"
#include "core/checkpoint_store.h"
#include "core/error.h"

namespace pbac::run {
namespace {

namespace fs = std::filesystem;

// section.key -> value of a Settings::ToJson() object.
std::vector<std::pair<std::string, nlohmann::json>> Flatten(const nlohmann::json& config) {
  std::vector<std::pair<std::string, nlohmann::json>> flat;
  for (const auto& [section, entries] : config.items()) {
    if (!entries.is_object()) {
      flat.emplace_back(section, entries);
      continue;
    }
    for (const auto& [key, value] : entries.items()) flat.emplace_back(section + "." + key, value);
  }
  std::sort(flat.begin(), flat.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return flat;
}

}  // namespace

bool SummarySaysSolved(const nlohmann::json& summary) {
  return summary.is_object() && summary.contains("stopped") && summary["stopped"] == "solved";
}

namespace {
constexpr std::string_view kResumeChangeableKeys[] = {"training.max_steps", "system.threads"};
constexpr std::string_view kResumeChangeableSection = "logging.";
}  // namespace

bool ResumeMayChange(std::string_view key) {
  return std::find(std::begin(kResumeChangeableKeys), std::end(kResumeChangeableKeys), key) !=
             std::end(kResumeChangeableKeys) ||
         key.starts_with(kResumeChangeableSection);
}

std::string ResumeChangeableText() {
  std::string text;
  for (std::string_view key : kResumeChangeableKeys) text += std::string(key) + ", ";
  return text + std::string(kResumeChangeableSection) + "*";
}

std::vector<std::string> ConfigDifferences(const nlohmann::json& run_config,
                                           const nlohmann::json& config) {
  const auto a = Flatten(run_config), b = Flatten(config);
  // A key the run lacks but this command has at its default: added to pbac after the run was
  // written, and its default is what the run ran with (DefaultRunConfig). Defaults are looked up
  // only when such a key occurs.
  std::optional<std::map<std::string, nlohmann::json>> defaults;
  const auto AtDefault = [&](const std::string& key, const nlohmann::json& value) {
    if (!defaults) {
      defaults.emplace();
      const nlohmann::json* model = config.contains("model") ? &config["model"] : nullptr;
      if (model != nullptr && model->is_object() && model->contains("name") &&
          (*model)["name"].is_string()) {
        if (const auto d = DefaultRunConfig((*model)["name"].get<std::string>())) {
          for (auto& [k, v] : Flatten(*d)) defaults->emplace(k, v);
        }
      }
    }
    const auto it = defaults->find(key);
    return it != defaults->end() && it->second == value;
  };
  std::vector<std::string> out;
  size_t i = 0, j = 0;
  while (i < a.size() || j < b.size()) {
    const bool take_a = j == b.size() || (i < a.size() && a[i].first < b[j].first);
    const bool take_b = i == a.size() || (j < b.size() && b[j].first < a[i].first);
    if (take_a) {
      if (!ResumeMayChange(a[i].first)) {
        out.push_back(fmt::format("{}: the run has {}, this command does not have the key",
                                  a[i].first, a[i].second.dump()));
      }
      ++i;
    } else if (take_b) {
      if (!ResumeMayChange(b[j].first) && !AtDefault(b[j].first, b[j].second)) {
        out.push_back(fmt::format("{}: the run does not have the key, this command has {}",
                                  b[j].first, b[j].second.dump()));
      }
      ++j;
    } else {
      if (a[i].second != b[j].second && !ResumeMayChange(a[i].first)) {
        out.push_back(fmt::format("{}: the run has {}, this command {}", a[i].first,
                                  a[i].second.dump(), b[j].second.dump()));
      }
      ++i;
      ++j;
    }
  }
  return out;
}

nlohmann::json WithoutResumableKeys(const nlohmann::json& config) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [key, value] : Flatten(config)) {
    if (ResumeMayChange(key)) continue;
    const size_t dot = key.find('.');
    if (dot == std::string::npos) {
      out[key] = value;
    } else {
      out[key.substr(0, dot)][key.substr(dot + 1)] = value;
    }
  }
  return out;
}

namespace {

// dir/config.json, checked to hold a "config" object.
nlohmann::json ReadRunConfigFile(const fs::path& dir) {
  const fs::path path = dir / "config.json";
  std::ifstream in(path);
  if (!in) core::Fail(core::ErrorKind::kInputData, "{} is not a run folder: no config.json", dir.string());
  nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("config") || !j["config"].is_object()) {
    core::Fail(core::ErrorKind::kInputData, "{} is not a pbac run config (no \"config\" object)",
               path.string());
  }
  return j;
}

}  // namespace

nlohmann::json ReadRunConfig(const fs::path& dir) { return ReadRunConfigFile(dir)["config"]; }

std::string RunBuildName(const fs::path& dir) {
  const nlohmann::json j = ReadRunConfigFile(dir);
  return provenance::BuildName(j.contains("provenance") ? j["provenance"] : nlohmann::json());
}

namespace {

// The run folders under seed_dir with this config, newest first (run ids start with the UTC
// time). Unreadable or foreign folders are skipped.
std::vector<fs::path> RunsWithConfig(const fs::path& seed_dir, const nlohmann::json& config) {
  std::vector<fs::path> runs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(seed_dir, ec)) {
    if (!entry.is_directory()) continue;
    try {
      if (ConfigDifferences(ReadRunConfig(entry.path()), config).empty()) runs.push_back(entry.path());
    } catch (const core::Error&) {
    }
  }
  std::sort(runs.begin(), runs.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() > b.filename().string();
  });
  return runs;
}

}  // namespace

std::optional<fs::path> FindResumableRun(const fs::path& seed_dir, const nlohmann::json& config) {
  for (const fs::path& dir : RunsWithConfig(seed_dir, config)) {
    if (fs::exists(dir / "summary.json")) continue;
    if (!core::CheckpointStore(dir / "checkpoints", 1).List().empty()) return dir;
  }
  return std::nullopt;
}

std::optional<FinishedRun> FindFinishedRun(const fs::path& seed_dir, const nlohmann::json& config) {
  for (const fs::path& dir : RunsWithConfig(seed_dir, config)) {
    std::ifstream in(dir / "summary.json");
    if (!in) continue;
    const nlohmann::json summary = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (summary.is_object() && summary.contains("env_steps") && summary["env_steps"].is_number_integer()) {
      return FinishedRun{dir, summary["env_steps"].get<int64_t>(), SummarySaysSolved(summary)};
    }
  }
  return std::nullopt;
}

}  // namespace pbac::run
