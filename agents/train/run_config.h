// Everything a `pbac train` run is configured by, and its binding to config keys.
//
//   train::RunConfig run;
//   core::Settings settings;
//   train::RegisterRunSettings(settings, run);   // every key, with defaults, ranges and help
//   settings.LoadTomlFile(path);                 // optional; defaults < file < flags
//   settings.ApplyFlags(args);
//   run.Validate();                              // cross-key checks (e.g. warm-up <= max_steps)
//
// Keys follow ObjectRL's sections (env, training, system, logging, model) with CleanRL's
// aliases (--env-id, --seed, --total-timesteps, --num-envs). Each component later receives only
// its own struct (TrainerConfig, PbacConfig, TaskOptions).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "agents/pbac_config.h"
#include "agents/train/trainer.h"
#include "core/settings.h"
#include "vecenv/registry.h"

namespace pbac::train {

struct RunConfig {
  // env
  std::string env_name = "hopper";
  vecenv::TaskOptions task_options;
  std::string model_file;  // env.model_file; Validate() copies it into task_options when non-empty
  // model
  std::string model_name = "pbac";
  agents::PbacConfig pbac;
  // training (num_envs and seed live here too, set from env.num_envs and system.seed)
  TrainerConfig trainer;
  // system
  int64_t seed = 1;
  int threads = 1;
  // logging
  std::string result_path = "runs";
  int64_t log_every_updates = 1000;
  bool progress = true;
  int64_t checkpoint_every = 50'000;  // env steps between checkpoints (0: only at stops and the end)
  int keep_checkpoints = 2;

  // Cross-key checks and derived fields (trainer.seed); throws core::Error(kUsage).
  void Validate();
};

// Registers every key of RunConfig on `settings` (the fields' current values are the defaults).
void RegisterRunSettings(core::Settings& settings, RunConfig& run);

// The flags that reproduce a resolved configuration (core::Settings::ToJson(), as saved in a
// run's config.json): "--section.key=value" for every key, so a saved run is re-read through the
// same strict parser.
std::vector<std::string> FlagsFromConfigJson(const nlohmann::json& config);

}  // namespace pbac::train
