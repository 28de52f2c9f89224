#include "apps/pbac/train_help.h"

#include <algorithm>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "agents/registry.h"
#include "run/run_config.h"
#include "core/settings.h"

namespace pbac::app {
namespace {

// Shown with their defaults (those the chosen algorithm does not have are left out).
constexpr const char* kMostUsedKeys[] = {
    "env.name",           "env.num_envs",   "training.max_steps", "training.warmup_steps",
    "training.eval_frequency", "model.name", "model.num_critics", "system.threads",
    "system.seed",        "logging.result_path", "logging.checkpoint_every"};

struct Row {
  std::string left, right;
};

// `text` in lines of at most `columns` characters (a longer word stays whole).
std::vector<std::string> Wrap(const std::string& text, size_t columns) {
  std::vector<std::string> lines(1);
  size_t begin = 0;
  while (begin < text.size()) {
    size_t end = text.find(' ', begin);
    if (end == std::string::npos) end = text.size();
    const std::string_view first = std::string_view(text).substr(begin, end - begin);
    if ((first == ">=" || first == "<=" || first == ">" || first == "<") && end < text.size()) {
      end = text.find(' ', end + 1);  // ">= 0" stays on one line
      if (end == std::string::npos) end = text.size();
    }
    const std::string word = text.substr(begin, end - begin);
    if (!lines.back().empty() && lines.back().size() + 1 + word.size() > columns) {
      lines.emplace_back();
    }
    lines.back() += (lines.back().empty() ? "" : " ") + word;
    begin = end + 1;
  }
  return lines;
}

// Two columns, the right one wrapped to a 100-column terminal.
std::string Rows(const std::vector<Row>& rows) {
  size_t width = 0;
  for (const Row& r : rows) width = std::max(width, r.left.size());
  width = std::min<size_t>(width, 32);
  std::string out;
  for (const Row& r : rows) {
    const std::vector<std::string> lines = Wrap(r.right, 100 - width - 4);
    for (size_t i = 0; i < lines.size(); ++i) {
      const std::string left = i == 0 && r.left.size() <= width ? r.left : "";
      if (i == 0 && r.left.size() > width) out += fmt::format("  {}\n", r.left);
      out += fmt::format("  {:{}}  {}\n", left, width, lines[i]);
    }
  }
  return out;
}

}  // namespace

std::string TrainHelpText(std::span<const std::string> flags) {
  run::RunConfig run;
  {
    core::Settings first;  // model.name only, as run::LoadRunSettings reads it
    run::AddModelNameKey(first, run.model_name);
    first.IgnoreUnknownKeys();
    first.ApplyFlags(flags);
  }
  core::Settings settings;
  run::RegisterRunSettings(settings, run);  // the defaults: no file, no flags
  const std::vector<std::string> keys = settings.Keys();
  // model.name's own default is that of a run that does not choose one.
  run::RunConfig default_run;
  core::Settings defaults;
  run::RegisterRunSettings(defaults, default_run);

  std::string out =
      "Usage: pbac train [--config FILE.toml] [--section.key VALUE ...] [--resume auto|never|PATH]\n"
      "                  [--overwrite] [--no-space-check] [--allow-changed-model]\n"
      "       pbac train [--model.name NAME] --help-keys\n"
      "\n"
      "Trains an agent and writes its run folder, RESULT_PATH/ENV/ALGORITHM/seed_NNN/RUN_ID/.\n"
      "Settings: defaults < the --config file ([section] then key = value) < flags\n"
      "(--section.key VALUE or --section.key=VALUE; booleans --section.key / --no-section.key).\n";

  // The sections, in registration order, with their number of keys.
  std::vector<std::pair<std::string, int>> sections;
  for (const std::string& key : keys) {
    const size_t dot = key.find('.');
    const std::string section = dot == std::string::npos ? "" : key.substr(0, dot);
    const auto it = std::find_if(sections.begin(), sections.end(),
                                 [&](const auto& s) { return s.first == section; });
    if (it == sections.end()) {
      sections.emplace_back(section, 1);
    } else {
      ++it->second;
    }
  }
  std::vector<Row> rows;
  for (const auto& [section, count] : sections) {
    rows.push_back({section.empty() ? "(top level)" : "[" + section + "]",
                    fmt::format("{} key{}", count, count == 1 ? "" : "s")});
  }
  out += fmt::format("\nSections (model.name = {}):\n", run.model_name) + Rows(rows);

  rows.clear();
  for (const char* key : kMostUsedKeys) {
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) continue;
    const core::Settings::KeyHelp k =
        (std::string_view(key) == "model.name" ? defaults : settings).DescribeKey(key);
    std::string details = "default " + k.default_text;
    if (!k.range.empty()) details += "; " + k.range;
    rows.push_back({k.flag, fmt::format("{} ({})", k.help, details)});
  }
  out += "\nMost used keys:\n" + Rows(rows);

  out += "\nTrain flags:\n" +
         Rows({{"--config FILE.toml", "settings from a TOML file (flags override it)"},
               {"--resume auto|never|PATH",
                "auto: continue the newest unfinished run with this config (a finished one: "
                "nothing to do); never (default): a new run; PATH: that run folder or checkpoint"},
               {"--overwrite", "replace a run folder of the same id instead of refusing"},
               {"--no-space-check", "skip the free-space check for checkpoints"},
               {"--allow-changed-model",
                "resume even if env.model_file changed since the run began (warns)"},
               {"--help-keys", "every key with its type, default and range, then exit"},
               {"-h, --help", "this help"}});
  out +=
      "\nEvery key: pbac train --help-keys\n"
      "An algorithm's keys: pbac train --model.name NAME --help-keys (the names: pbac algorithms)\n";
  return out;
}

}  // namespace pbac::app
