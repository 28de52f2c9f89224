// The local executor of a sweep: keeps up to `jobs` `pbac train` processes going on this machine.
//
//   run::LocalOptions options{.pbac = "/path/to/pbac", .sweep_dir = dir, .jobs = 2};
//   int exit_code = run::RunSweepLocally(spec_json, runs, options);
//
// Each run is `pbac train <its flags> --resume auto` (or --resume DIR for a finished run asked to
// go further), its stdout and stderr appended to its log in SWEEP_DIR/logs/. Runs already done
// are skipped, unfinished ones resume from their checkpoints, failed ones are skipped unless
// retry_failed. Children run in their own process group, so a Ctrl-C at the terminal reaches the
// sweep alone: on SIGINT or SIGTERM it sends each child one SIGTERM (a child checkpoints and
// exits 143: resumable), waits for them, writes the manifest and exits 128 + the signal. A child
// whose sweep dies gets SIGTERM from the kernel (PR_SET_PDEATHSIG) and checkpoints the same way.
// A progress line for the whole sweep goes to stderr: runs done / running / failed / left, the
// children's env steps per second summed (from their progress lines) and the ETA.
//
// Exit code: 0 when every run is done, 1 when some failed or are written by other processes
// (the line says which), 128 + N when stopped by signal N.
#pragma once

#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "run/sweep_spec.h"

namespace pbac::run {

struct LocalOptions {
  std::filesystem::path pbac;       // the pbac executable the runs use
  std::filesystem::path sweep_dir;  // sweep.json and logs/
  int jobs = 1;
  int threads_per_run = 1;
  bool retry_failed = false;
  double progress_every_s = 30;     // progress lines when stderr is not a terminal
};

int RunSweepLocally(const nlohmann::json& spec, const std::vector<SweepRun>& runs,
                    const LocalOptions& options);

}  // namespace pbac::run
