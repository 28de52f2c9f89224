// The run folder: runs/{env}/{algo}/seed_{NNN}/{run_id}/ with
//   config.json    the resolved config plus provenance (versions, compiler, CPU, threads)
//   metrics.jsonl  one JSON object per line; the first line is the schema. CleanRL tags:
//                  charts/episodic_return, charts/episodic_length, losses/*, eval/*.
//                  Deterministic: byte-identical for two runs with the same seed.
//   timing.jsonl   wall-clock figures only (charts/SPS, time/elapsed_s).
//   eval.csv       step,episode,return,length — one row per evaluation episode; with
//                  RunInfo::success a fifth column, success (0 or 1: the episode's success at its
//                  last step), and eval/success_rate in metrics.jsonl. Deterministic.
//   episodes.csv   SB3 monitor.csv layout: "#{json header}", then r,l,t (t is wall-clock).
//   diagnostics.jsonl  with RunInfo::diagnostics: a schema line (the coverage projection: axis
//                  labels, ranges, cells per axis), then one line per evaluation with every field
//                  of train::DiagnosticsRecord, the visited cells as [x, y, visits] triples.
//                  Deterministic. Its scalars also go to metrics.jsonl as diagnostics/*.
//   summary.json   final mean return, IQM of the final evaluation, normalised area under the
//                  evaluation curve, episodes, physics resets; wall time and steps/s under
//                  "timing". With RunInfo::success also final_success_rate; a run that
//                  training.stop_when_solved ended has "stopped": "solved" and "solved_step"
//                  (train::TrainResult::solved_step), and is as finished as one that reached max_steps.
// Non-finite numbers are written as the strings "nan", "inf", "-inf" (JSON has none), so a
// diverging loss stays visible. Every write is checked: a failure throws core::Error(kIo)
// naming the file. Files are flushed at every evaluation.
//
// One writer per folder: a writer holds the folder's core::DirLock for its lifetime. A new run
// takes it before writing anything (and before replacing a folder with `overwrite`); a resumed
// run is handed it by the caller, who takes it before reading the checkpoint, so that a folder
// another process writes is refused (kUsage, naming that process) before any work.
//
// Resume: CurrentState() flushes the files and returns how many lines each holds; a checkpoint
// keeps it (line counts, unlike byte offsets, are the same in every run with the seed, so the
// checkpoint stays byte-identical). RunWriter::Resume reopens the folder, cuts every file back
// after that many lines (no row lost or duplicated: the resumed run writes the rest again),
// continues the clock from the last time recorded in timing.jsonl / episodes.csv, and appends.
#pragma once

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "agents/train/trainer.h"
#include "core/dir_lock.h"

namespace pbac::run {

struct RunInfo {
  std::string env_id;
  std::string algo;
  uint64_t seed = 0;
  nlohmann::json config;     // the resolved configuration
  nlohmann::json provenance; // versions, compiler, CPU, threads
  std::vector<std::string> update_metrics;  // the agent's metric names (losses/<name> tags)
  bool diagnostics = false;                  // train::TrainerConfig::diagnostics: diagnostics.jsonl
  vecenv::CoverageProjection coverage;       // the task's, for diagnostics.jsonl's schema
  bool success = false;  // the task's TaskSpec::has_success: eval.csv's success column
};

class RunWriter : public train::TrainSink {
 public:
  // What a checkpoint keeps of the writer (no padding: equal states give equal bytes).
  struct State {
    int64_t metrics_lines, timing_lines, eval_lines, episodes_lines;  // headers included
    int64_t diagnostics_lines;  // 0 without diagnostics.jsonl
    int64_t last_timing_step;
  };

  // Creates the folder (run_id = UTC time + hash of the config) and writes config.json and the
  // file headers. Throws core::Error(kUsage) if that folder exists already (the same config
  // started twice within a second) unless `overwrite`, then replaces it; kIo if the folder or a
  // file cannot be created.
  RunWriter(const std::filesystem::path& result_root, const RunInfo& info,
            int64_t log_every_updates, bool overwrite = false);

  // Reopens an existing run folder at a checkpoint's State: rewrites config.json (whitelisted
  // keys may have changed), removes summary.json (written again at the new end), cuts the four
  // files after their checkpointed line counts and appends. Throws core::Error(kIo) if a file is missing or has fewer lines.
  static RunWriter Resume(const std::filesystem::path& dir, core::DirLock lock,
                          const RunInfo& info, int64_t log_every_updates, const State& state);

  const std::filesystem::path& dir() const { return dir_; }
  // Flushes every file (kIo on failure, e.g. a full disk) and returns the line counts.
  State CurrentState();

  void OnEpisode(const train::EpisodeRecord& episode) override;
  void OnUpdate(int64_t global_step, int64_t update,
                std::span<const agents::Metric> metrics) override;
  void OnEval(const train::EvalRecord& eval) override;
  void OnDiagnostics(const train::DiagnosticsRecord& diagnostics) override;
  // Writes summary.json and returns its contents.
  nlohmann::json Finish(const train::TrainResult& result);

 private:
  // One output file; every line goes through WriteLine, which counts it.
  struct File {
    const char* name = "";
    std::ofstream out;
    int64_t lines = 0;
  };

  RunWriter(std::filesystem::path dir, int64_t log_every_updates);
  void WriteConfig(const RunInfo& info) const;
  void Create(File& file, const char* name);
  void WriteLine(File& file, const std::string& line);
  void FlushAll();
  double ElapsedSeconds() const;

  std::filesystem::path dir_;
  std::optional<core::DirLock> lock_;  // held while this writer lives: one writer per folder
  int64_t log_every_updates_;
  double elapsed_before_ = 0;  // seconds of the run before this process (resume)
  std::chrono::steady_clock::time_point start_;
  int64_t last_timing_step_ = 0;
  double last_timing_seconds_ = 0;
  File metrics_, timing_, eval_, episodes_;
  std::optional<File> diagnostics_;  // with RunInfo::diagnostics
  bool success_ = false;             // RunInfo::success
};

// A finite number as itself, a non-finite one as "nan" / "inf" / "-inf".
nlohmann::json JsonNumber(double value);

}  // namespace pbac::run
