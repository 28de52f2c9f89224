// Everything a `pbac train` run is configured by, and its binding to config keys.
//
//   run::RunConfig run;
//   core::Settings settings;
//   run::LoadRunSettings(settings, run, toml_path, flags);  // defaults < file < flags
//   run.Validate();                              // cross-key checks (e.g. warm-up <= max_steps)
//
// Keys follow ObjectRL's sections (env, training, system, logging, model) with CleanRL's
// aliases (--env-id, --seed, --total-timesteps, --num-envs). model.name picks the algorithm
// (agents/registry.h), and with it which model.* keys exist and their defaults (and the
// algorithm's training defaults, e.g. REDQ's 20 updates per step). Each component later
// receives only its own struct (train::TrainerConfig, the algorithm's config, TaskOptions).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "agents/agent.h"
#include "agents/train/trainer.h"
#include "core/settings.h"
#include "vecenv/registry.h"

namespace pbac::run {

struct RunConfig {
  // env
  std::string env_name = "hopper";
  vecenv::TaskOptions task_options;
  std::string model_file;  // env.model_file; Validate() copies it into task_options when non-empty
  // model
  std::string model_name = "pbac";
  std::unique_ptr<agents::AgentConfig> model;  // of model_name, made by RegisterRunSettings
  // training (num_envs and seed live here too, set from env.num_envs and system.seed)
  train::TrainerConfig trainer;
  // system
  int64_t seed = 1;
  int threads = 1;
  // logging
  std::string result_path = "runs";
  std::string label;  // logging.label: the run's name in pbac report (empty: derived there)
  int64_t log_every_updates = 1000;
  bool progress = true;
  int64_t video_every = 0;  // env steps between evaluation videos in the run folder (0: none)
  double progress_every_s = 30;  // seconds between progress lines when stderr is not a terminal
  int64_t checkpoint_every = 50'000;  // env steps between checkpoints (0: only at stops and the end)
  int keep_checkpoints = 2;

  // Cross-key checks and derived fields (trainer.seed); throws core::Error(kUsage).
  void Validate();
};

// Registers every key of RunConfig for the algorithm run.model_name on `settings`: run.model
// becomes that algorithm's default config, its training defaults are applied, then every
// field's current value is its key's default. model.name itself is registered too, but changing
// it afterwards is a bug (which keys exist depends on it): use LoadRunSettings.
void RegisterRunSettings(core::Settings& settings, RunConfig& run);

// model.name alone, bound to `model_name` (the first pass of LoadRunSettings, which reads it
// before it knows which model.* keys exist).
void AddModelNameKey(core::Settings& settings, std::string& model_name);

// Reads a run's configuration into `run` through `settings` (fresh): model.name first (flags >
// file > default), because it decides which model.* keys exist, then every key strictly from
// the TOML file (if toml_path is not empty) and the flags. A model.* key of another algorithm
// is refused naming the algorithms that have it.
void LoadRunSettings(core::Settings& settings, RunConfig& run, const std::string& toml_path,
                     std::span<const std::string> flags);

// The same for a resolved configuration (a run's config.json "config" object, as
// core::Settings::ToJson() writes it): its values are applied as they are, strictly (an unknown
// key, a wrong type or an out-of-range value is core::Error(kUsage) naming `source_name`).
void LoadRunSettingsFromJson(core::Settings& settings, RunConfig& run,
                             const nlohmann::json& config, std::string_view source_name);

// Every key's default for the algorithm `model_name`, as Settings::ToJson() writes a resolved
// configuration (the algorithm's training defaults applied); nullopt for an unknown algorithm.
// A key added to pbac keeps the old behaviour at its default, so this is also what a run written
// before the key existed ran with (ConfigDifferences relies on it).
std::optional<nlohmann::json> DefaultRunConfig(const std::string& model_name);

}  // namespace pbac::run
