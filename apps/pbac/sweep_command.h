// `pbac sweep`: algorithms x tasks x crossed keys x seeds as `pbac train` runs (run/sweep_spec.h),
// on this machine (run/sweep_local.h), with a manifest (run/sweep_state.h).
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace pbac::app {

struct SweepArgs {
  std::string file;                 // sweep TOML (optional)
  std::string algos, envs, seeds;   // comma lists; replace the file's
  std::vector<std::string> set;     // KEY=V1,V2,...
  std::optional<std::string> out;   // sweep folder (default sweeps/<file stem or "sweep">)
  int jobs = 1;
  bool jobs_given = false;          // slurm: the array's %N limit only when --jobs was given
  int threads_per_run = 1;
  double progress_every_s = 30;
  std::string executor = "local";   // local | slurm
  std::string partition, time_limit;  // slurm: --partition, --time
  std::vector<std::string> sbatch_lines;  // slurm: extra #SBATCH options
  bool retry_failed = false;
  bool dry_run = false;
  std::string status_dir;           // --status DIR: show a sweep's state and exit
};

int RunSweepCommand(const SweepArgs& args);

}  // namespace pbac::app
