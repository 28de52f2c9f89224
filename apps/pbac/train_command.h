// `pbac train [--config FILE.toml] [--resume auto|never|PATH] [--overwrite] [--no-space-check]
// [--section.key value ...]`: trains an agent and writes its
// run folder (see run/run_writer.h). `pbac train --help` (-h) summarises it
// (apps/pbac/train_help.h); `pbac train --help-keys` lists every key.
#pragma once

#include <string>
#include <vector>

namespace pbac::app {

// Runs the command; returns the process exit code. Throws core::Error for bad input.
int RunTrainCommand(const std::vector<std::string>& args);

}  // namespace pbac::app
