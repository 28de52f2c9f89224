// The state of each run of a sweep, and the sweep's manifest (SWEEP_DIR/sweep.json).
//
// The run folders are the truth: a run is done when a folder with its configuration has a
// summary.json that reached its max_steps, running when such a folder's lock is held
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

// The state of every run now: the folders' (FindRunOnDisk) merged with what `previous` (the
// manifest read back, matched by run id) recorded: a recorded failure stands unless the folders
// say done or running, or `retry_failed`; attempts carry over.
std::vector<RunStatus> CurrentStatus(const std::vector<SweepRun>& runs,
                                     const std::optional<Manifest>& previous, bool retry_failed);

}  // namespace pbac::run
