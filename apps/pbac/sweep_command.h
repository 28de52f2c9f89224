// `pbac sweep`: algorithms x tasks x crossed keys x seeds as `pbac train` runs (run/sweep_spec.h),
// on this machine (run/sweep_local.h), with a manifest (run/sweep_state.h).
#pragma once

#include <string>
#include <vector>

namespace pbac::app {

struct SweepArgs {
  std::string file;                 // sweep TOML (optional)
  std::string algos, envs, seeds;   // comma lists; replace the file's
  std::vector<std::string> set;     // KEY=V1,V2,...
  std::string out;                  // sweep folder (default sweeps/<file stem or "sweep">)
  int jobs = 1;
  int threads_per_run = 1;
  double progress_every_s = 30;
  bool retry_failed = false;
  bool dry_run = false;
  std::string status_dir;           // --status DIR: show a sweep's state and exit
};

int RunSweepCommand(const SweepArgs& args);

}  // namespace pbac::app
