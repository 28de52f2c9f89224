// The state of each run of a sweep, and the sweep's manifest (SWEEP_DIR/sweep.json).
//
// The run folders are the truth: a run is done when a folder with its configuration has a
// summary.json that reached its max_steps (or says training.stop_when_solved ended it: "stopped":
// "solved"), running when such a folder's lock is held
// (core::DirLock), resumable when one has a checkpoint. The manifest adds what folders cannot
// tell: that a run failed (exit code, last error line), how often it was started, and its log.
// It is rewritten atomically (temp file, fsync, rename) on every change of state, so a reader
// never sees half a file.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "run/sweep_spec.h"

namespace pbac::run {

enum class RunState { kPending, kRunning, kDone, kFailed, kResumable };
std::string_view RunStateName(RunState state);

struct RunStatus {
  RunState state = RunState::kPending;
  std::filesystem::path run_dir;  // empty until a folder with the run's config exists
  pid_t pid = 0;                  // running: the writer's pid (0 if not yet known)
  int64_t steps = 0;              // env steps done: summary.json's, or the last progress line's
  std::optional<int> exit_code;   // failed: the exit code (128 + N when killed by signal N)
  std::string error;              // failed: the last error line of its log
  int attempts = 0;               // times this sweep folder started it
  std::string slurm_task;         // "JOBID_INDEX" of its last submission to Slurm, else ""
};

// What the run folders under run.seed_dir say about `run` (see the top of this file); kPending
// when no folder matches. Unreadable or foreign folders are skipped.
RunStatus FindRunOnDisk(const SweepRun& run);

// The log of one run inside the sweep folder: logs/<id with '/' as '__'>.log.
std::filesystem::path RunLogPath(const std::filesystem::path& sweep_dir, const SweepRun& run);

struct Manifest {
  nlohmann::json spec;  // SweepSpec::ToJson
  int threads_per_run = 1;
  std::vector<SweepRun> runs;
  std::vector<RunStatus> status;  // one per run
};

std::filesystem::path ManifestPath(const std::filesystem::path& sweep_dir);
// Writes sweep.json atomically (kIo on failure; an existing file is then untouched).
void WriteManifest(const std::filesystem::path& sweep_dir, const Manifest& manifest);
// Reads sweep.json; nullopt when there is none; core::Error(kInputData) naming the file when it
// is not a complete pbac sweep manifest.
std::optional<Manifest> ReadManifest(const std::filesystem::path& sweep_dir);

// A sweep folder holds one grid: running it again with more seeds, tasks, algorithms or steps
// extends it; a grid without one of its runs, or with another configuration for one (up to the
// resume-changeable keys), is another sweep: core::Error(kUsage), because its results would mix
// with this one's.
void RequireSameOrLargerGrid(const Manifest& previous, const std::vector<SweepRun>& runs,
                             const std::filesystem::path& sweep_dir);

// `pbac train`'s arguments (after the program name) for `run` in its current state: its flags,
// progress lines every few seconds for the sweep to read (unless the run sets
// logging.progress_every_s), and --resume: the known folder by path (which also continues a
// finished run asked for more steps, where --resume auto would start again), else auto.
std::vector<std::string> TrainArgs(const SweepRun& run, const RunStatus& status);

// The line that starts each attempt in a run's log (and that ends what the last attempt wrote).
inline constexpr const char* kAttemptHeader = "==== pbac sweep: ";

// What the last attempt in a run's log says: its last progress line ("step N/M (..%), X
// steps/s", apps/pbac/progress.h; "-- steps/s" while unknown) and its last error line.
struct LogTail {
  int64_t step = 0;
  double steps_per_s = 0;  // 0: not known
  std::string error;  // the last "pbac: ..." line, else the last non-empty line
};
LogTail ReadLogTail(const std::filesystem::path& log);

// The state of every run now: the folders' (FindRunOnDisk) merged with what `previous` (the
// manifest read back, matched by run id) recorded: a recorded failure stands unless the folders
// say done or running, or `retry_failed`; attempts carry over.
std::vector<RunStatus> CurrentStatus(const std::vector<SweepRun>& runs,
                                     const std::optional<Manifest>& previous, bool retry_failed);

}  // namespace pbac::run
