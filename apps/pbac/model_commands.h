// Commands on a finished run folder:
//   pbac eval --run DIR [--episodes N] [--threads T]   re-evaluates the saved final policy
//   pbac export --run DIR [--out FILE]                 writes the networks as safetensors
// The run's config.json is re-read through the same strict parser as `pbac train`, and the
// weights come from DIR/final_model.safetensors (agents/train/safetensors.h documents the tensor
// names). A missing or damaged run folder is an input-data error (exit 3).
// `eval` plays fresh episodes from the eval envs' reset streams at their start (the initial
// states of the run's first evaluation), so it reproduces itself, not the run's last evaluation.
#pragma once

#include <string>

namespace pbac::app {

int RunEvalCommand(const std::string& run_dir, int episodes, int threads);
int RunExportCommand(const std::string& run_dir, const std::string& out_path);

}  // namespace pbac::app
