// A sweep: every combination of task × algorithm × crossed key values × seed is one `pbac train`
// run, in the run folder that command gives it.
//
//   run::SweepSpec spec;
//   run::LoadSweepFile("experiments/pilot.toml", spec);      // optional; flags then replace lists
//   spec.algos = run::ParseNameList("pbac,sac", "--algos");
//   spec.SetKey(run::ParseSetFlag("model.num_critics=5,10"));
//   std::vector<run::SweepRun> runs = run::ExpandSweep(spec, /*threads_per_run=*/1);
//
// The sweep file (TOML):
//   algos = ["pbac", "sac"]                 # model.name values
//   envs = ["cartpole-swingup_sparse"]      # env.name values
//   seeds = "1-5"                           # or [1, 2, 3], or "1-3,7"
//   [set]                                   # any pbac train key: a value is fixed, an array of
//   "training.max_steps" = 100000           # several values is crossed (nested tables such as
//   "model.num_critics" = [5, 10]           # [set.training] work too)
//   [variants.full]                         # optional: named configurations, each run in turn
//   [variants.no_kl]                        # (one at a time, unlike the crossed keys; in name
//   "model.loss_kl_term" = false            # order): each table's keys (single values) override
//                                           # [set] for the runs of that variant, labelled
//                                           # ALGO:NAME in pbac report (logging.label)
//
// ExpandSweep resolves and validates every run's configuration with the same strict parser as
// `pbac train` before anything runs, so a bad key or value stops the sweep at once (exit 2, naming
// the run). The order is seed-major (seed 1 of every configuration first, so the first results
// cover the whole grid), then task, algorithm, variant and the crossed keys in the order given.
// A variant is part of the run's id ("variant=NAME/") and of its crossed values. List
// problems (empty items, repeats, bad seed ranges, the reserved keys below in [set]) are
// core::Error(kUsage) naming the flag or file.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace pbac::run {

struct SweepKey {
  std::string key;                  // a pbac train key, e.g. "model.num_critics"
  std::vector<std::string> values;  // as typed; one value: fixed, several: crossed
};

// A named configuration of the sweep: its keys override [set] (and --set) for its runs.
struct SweepVariant {
  std::string name;
  std::vector<std::pair<std::string, std::string>> keys;  // key, value (one value each)
};

struct SweepSpec {
  std::vector<std::string> algos, envs;
  std::vector<int64_t> seeds;
  std::vector<SweepKey> set;  // in the order given; a key set again replaces its values
  std::vector<SweepVariant> variants;  // empty: one configuration, [set] alone

  // Adds `key` or replaces its values (the command line after the file).
  void SetKey(SweepKey key);
  nlohmann::json ToJson() const;
};

// The keys a sweep sets itself, refused in [set] / --set: model.name (algos), env.name (envs),
// system.seed (seeds), system.threads (--threads-per-run), and their aliases.
bool IsReservedSweepKey(std::string_view key);

// "pbac,sac" -> {"pbac", "sac"}: empty items and repeats are refused, naming `what`.
std::vector<std::string> ParseNameList(std::string_view text, std::string_view what);
// "1-5", "1,3,5", "1-3,7": non-negative integers, ranges ascending, no seed twice.
std::vector<int64_t> ParseSeedList(std::string_view text, std::string_view what);
// "key=v1,v2" (the form of --set).
SweepKey ParseSetFlag(std::string_view text);

// Reads a sweep file into `spec` (its lists replace spec's; its keys are added). Unreadable
// file, bad TOML, an unknown top-level key or a value of the wrong type: core::Error(kUsage)
// naming the file and the key.
void LoadSweepFile(const std::filesystem::path& path, SweepSpec& spec);

// One run of the sweep.
struct SweepRun {
  std::string id;  // "hopper/pbac/seed_001", with the crossed keys: "hopper/pbac/model.num_critics=5/seed_001"
  std::string env, algo;
  int64_t seed = 0;
  std::vector<std::pair<std::string, std::string>> crossed;  // this run's values of crossed keys
  std::vector<std::string> flags;  // pbac train's flags for it (system.threads included)
  nlohmann::json config;           // its resolved configuration (Settings::ToJson)
  int64_t max_steps = 0;           // training.max_steps
  std::filesystem::path seed_dir;  // result_path/env/algo/seed_NNN: where its run folder goes

  nlohmann::json ToJson() const;
  static SweepRun FromJson(const nlohmann::json& j);  // kInputData when a field is missing
};

// Every run of the grid, resolved and validated (see the top of this file). Throws
// core::Error(kUsage) for an empty list or a run whose configuration is refused.
std::vector<SweepRun> ExpandSweep(const SweepSpec& spec, int threads_per_run);

}  // namespace pbac::run
