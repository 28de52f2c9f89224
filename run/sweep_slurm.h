// The Slurm executor of a sweep: the runs still to do as one job array, one array task per run.
//
//   run::SlurmOptions options{.pbac = exe, .sweep_dir = dir, .jobs = 8, .partition = "cpu"};
//   int exit_code = run::SubmitSweepToSlurm(spec_json, runs, options);
//
// It writes SWEEP/slurm/sweep_<n>.sbatch (n counts the submissions) and submits it with
// `sbatch --parsable` (unless dry_run). Array task i execs `pbac train <run i's flags> --resume ...`
// with its output appended to the run's log in SWEEP/logs/, so:
// - `--signal=B:TERM@120`: 120 s before the time limit the batch shell, which *is* pbac (exec),
//   gets SIGTERM, checkpoints and exits 143; the same `pbac sweep` command later submits what is
//   left and the run continues from that checkpoint;
// - `--requeue`: a task the scheduler requeues (preemption, node failure, `scontrol requeue`) gets
//   one SIGTERM, checkpoints, and when it starts again `--resume auto` continues where it stopped.
// Which runs are submitted follows the local executor's rules (done: skipped; unfinished: resumed;
// failed: only with retry_failed). A sweep whose earlier array still has tasks in the queue
// (squeue) is refused, so a run never has two writers. The manifest records each run's
// "JOBID_INDEX"; `pbac sweep --status DIR` reads it back with squeue (SlurmQueueStates).
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "run/sweep_spec.h"

namespace pbac::run {

struct SlurmOptions {
  std::filesystem::path pbac;       // the pbac executable (the same path on the compute nodes)
  std::filesystem::path sweep_dir;
  int jobs = 0;                     // array tasks at once (the %N limit); 0: no limit
  int threads_per_run = 1;          // --cpus-per-task
  std::string partition, time_limit;
  std::vector<std::string> sbatch_lines;  // extra "#SBATCH ..." options, e.g. "--mem=4G"
  bool retry_failed = false;
  bool dry_run = false;             // write the script, submit nothing
};

int SubmitSweepToSlurm(const nlohmann::json& spec, const std::vector<SweepRun>& runs,
                       const SlurmOptions& options);

// squeue's state of every array task of `job_ids` still in the queue ("123_4" -> "RUNNING").
// core::Error(kIo) with squeue's message when it cannot be asked.
std::map<std::string, std::string> SlurmQueueStates(const std::vector<std::string>& job_ids);

}  // namespace pbac::run
