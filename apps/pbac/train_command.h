// `pbac train [--config FILE.toml] [--resume auto|never|PATH] [--overwrite] [--no-space-check]
// [--allow-changed-model] [--section.key value ...]`: trains an agent and writes its run folder
// (see run/run_writer.h). `pbac train --help` (-h) summarises it (apps/pbac/train_help.h);
// `pbac train --help-keys` lists every key. main.cc parses the command's own options with CLI11;
// everything else is a config key for core::Settings.
#pragma once

#include <string>
#include <vector>

#include "run/training_run.h"

namespace pbac::app {

struct TrainArgs {
  std::string config_path;          // --config: a TOML file of keys
  run::TrainingRunOptions options;  // --resume, --no-space-check, --overwrite, --allow-changed-model
  bool help = false;                // -h, --help
  bool help_keys = false;           // --help-keys
  std::vector<std::string> keys;    // the other arguments: --section.key value (core::Settings)
};

// Runs the command; returns the process exit code. Throws core::Error for bad input.
int RunTrainCommand(const TrainArgs& args);

}  // namespace pbac::app
