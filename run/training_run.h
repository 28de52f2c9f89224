// One `pbac train` run from its resolved configuration to its end, whatever front end starts it:
// which run folder it continues, the checks made before any work, the trainer and the run
// folder's writer, checkpoints, stop signals, and what a finished run leaves behind.
//
//   run::RunConfig run;  core::Settings settings;
//   run::LoadRunSettings(settings, run, toml_path, flags);  run.Validate();
//   auto training = run::TrainingRun::Open(run, settings.ToJson(), {.resume = "auto"});
//   if (!training) return 0;               // --resume auto: that run is already finished
//   training->AddSink(&my_progress_sink);  // the front end's own sinks, after the run writer
//   const run::TrainingRun::End end = training->Run();
//
// Contract:
// - Open refuses before writing anything: a run folder another process writes (kUsage, naming
//   that process), a config that differs from the continued run's (kUsage, naming the keys), a
//   changed user model file, logging.video_every on a task without a MuJoCo model, too little
//   memory, too little disk for the checkpoints (TrainingRunOptions::space_check), a continued
//   run without a valid checkpoint (kInputData). Damaged checkpoints are skipped with a line
//   each; a checkpoint computed by another ISA, MuJoCo build or pbac build warns once each that
//   the resumed run is no longer bit-identical to an uninterrupted one.
// - Run checkpoints into the run folder every logging.checkpoint_every env steps, on SIGUSR1,
//   and once more at the end or at a stop (SIGTERM or SIGINT: core::SignalWatch); a stop
//   returns with End::stop_signal set and nothing more written. A run that ends normally writes
//   final_model.safetensors and summary.json.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "agents/train/trainer.h"
#include "core/checkpoint_store.h"
#include "core/dir_lock.h"
#include "core/parallel.h"
#include "core/signals.h"
#include "run/run_config.h"
#include "run/run_writer.h"
#include "vecenv/task.h"

namespace pbac::run {

struct TrainingRunOptions {
  // "never" (a new run folder), "auto" (the newest run with this config under its seed folder:
  // an interrupted one continues, a finished one is done unless more steps are asked for), or
  // the path of a run folder or of one of its checkpoints.
  std::string resume = "never";
  bool space_check = true;          // refuse when the disk cannot hold the checkpoints
  bool overwrite = false;           // a new run replaces a folder of the same name
  bool allow_changed_model = false; // continue although env.model_file's content changed
};

class TrainingRun {
 public:
  // The run of `run` (validated; `config` its Settings::ToJson()), checked and set up as the
  // contract above says; nullptr when options.resume is "auto" and the run with this config is
  // already finished (a line on stderr says so).
  static std::unique_ptr<TrainingRun> Open(RunConfig& run, const nlohmann::json& config,
                                           const TrainingRunOptions& options);
  ~TrainingRun();

  const std::filesystem::path& dir() const { return writer_->dir(); }
  const vecenv::Task& task() const { return *task_; }
  const train::Trainer& trainer() const { return *trainer_; }
  // Another sink for the training events, called after the run writer, in the order added.
  void AddSink(train::TrainSink* sink) { sinks_.Add(sink); }

  struct End {
    train::TrainResult result;
    int stop_signal = 0;                  // non-zero: stopped by this signal before the end
    std::filesystem::path checkpoint;     // the last checkpoint written
    nlohmann::json summary;               // summary.json (null after a stop)
  };
  // Trains to training.max_steps, to a solve (training.stop_when_solved) or to a stop signal.
  End Run();

 private:
  class CheckpointControl;
  TrainingRun(RunConfig& run, const nlohmann::json& config);

  // Continues resume_dir from its newest valid checkpoint (its lock already held), or starts a
  // new run folder.
  void OpenWriter(const std::optional<std::filesystem::path>& resume_dir,
                  std::optional<core::DirLock> resume_lock, bool overwrite);

  RunConfig& run_;
  nlohmann::json config_;
  core::ThreadPool pool_;
  std::shared_ptr<const vecenv::Task> task_;
  std::unique_ptr<train::Trainer> trainer_;
  std::optional<RunWriter> writer_;
  train::MultiSink sinks_;
  // Installed once the run folder is open: a signal before that ends the process as usual, with
  // nothing of this run to checkpoint yet.
  std::optional<core::SignalWatch> signals_;
  std::optional<core::CheckpointStore> store_;
  std::unique_ptr<CheckpointControl> control_;
};

}  // namespace pbac::run
