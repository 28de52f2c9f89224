#include "run/training_run.h"

#include <cstdio>
#include <span>
#include <utility>
#include <vector>

#include "agents/replay_buffer.h"
#include "core/error.h"
#include "core/strings.h"
#include "kernels/gemm.h"
#include "modelio/agent_export.h"
#include "provenance/provenance.h"
#include "run/model_file_record.h"
#include "run/run_resume.h"
#include "vecenv/mujoco_model.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"

namespace pbac::run {
namespace fs = std::filesystem;

namespace {

std::string SectionText(const core::CheckpointReader& r, const char* name) {
  const std::vector<std::byte> bytes = r.ReadAll(name);
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
}

// Room for keep_checkpoints + 1 checkpoints of a full replay buffer (the +1 is the one being
// written before the oldest goes).
void RequireCheckpointSpace(const RunConfig& run, const vecenv::TaskSpec& spec, const fs::path& dir) {
  const int64_t replay = agents::ReplayBuffer::BytesNeeded(
      {.capacity = run.trainer.buffer_size, .obs_dim = spec.obs_dim, .act_dim = spec.act_dim});
  constexpr double kNetworksAndStateBytes = 64e6;  // networks, Adam moments, envs: generous
  const double one = static_cast<double>(replay) + kNetworksAndStateBytes;
  const double needed = one * (run.keep_checkpoints + 1);
  // The nearest existing folder on the way to `dir` tells the file system's free space.
  fs::path probe = fs::absolute(dir);
  std::error_code ec;
  while (!fs::exists(probe, ec) && probe.has_parent_path() && probe != probe.parent_path()) {
    probe = probe.parent_path();
  }
  const auto space = fs::space(probe, ec);
  if (ec) return;  // unknown: the writes themselves will say
  if (static_cast<double>(space.available) < needed) {
    core::Fail(core::ErrorKind::kIo,
               "not enough free space in {} for checkpoints: about {:.0f} MB needed ({} + 1 of up "
               "to {:.0f} MB each), {:.0f} MB free; free some space, lower "
               "training.buffer_size or logging.keep_checkpoints, or pass --no-space-check",
               dir.string(), needed / 1e6, run.keep_checkpoints, one / 1e6,
               static_cast<double>(space.available) / 1e6);
  }
}

// Which run folder `resume` continues (see TrainingRunOptions::resume); nullopt for a new run.
// `finished` is set when --resume auto finds the run done.
std::optional<fs::path> ResumeFolder(const RunConfig& run, const nlohmann::json& config,
                                     const std::string& resume, bool& finished) {
  finished = false;
  if (resume == "never") return std::nullopt;
  if (resume != "auto") {
    fs::path dir = resume;
    if (fs::is_regular_file(dir)) dir = dir.parent_path().parent_path();  // a checkpoint
    const std::vector<std::string> diff = ConfigDifferences(ReadRunConfig(dir), config);
    if (!diff.empty()) {
      core::Fail(core::ErrorKind::kUsage,
                 "--resume {}: the config differs from the run's in {} key(s): {} (only {} may "
                 "change)",
                 resume, diff.size(), core::JoinComma(diff), ResumeChangeableText());
    }
    return dir;
  }
  // The newest run with this config decides: an interrupted one continues; a finished one is
  // done, unless this command asks for more steps, which continues it.
  const fs::path seed_dir = fs::path(run.result_path) / run.env_name / run.model_name /
                            fmt::format("seed_{:03d}", run.seed);
  std::optional<fs::path> dir = FindResumableRun(seed_dir, config);
  const std::optional<FinishedRun> done = FindFinishedRun(seed_dir, config);
  if (done && (!dir || done->dir.filename() > dir->filename())) {
    if (done->solved) {  // training.stop_when_solved ended it: more steps change nothing
      std::fprintf(stderr, "pbac train: the run with this config is finished: it was solved "
                   "(training.stop_when_solved) at %lld env steps: %s; nothing to do\n",
                   static_cast<long long>(done->env_steps), done->dir.string().c_str());
      finished = true;
      return std::nullopt;
    }
    if (done->env_steps >= run.trainer.total_timesteps) {
      std::fprintf(stderr, "pbac train: the run with this config is finished (%lld env steps): "
                   "%s; nothing to do (a larger --total-timesteps continues it)\n",
                   static_cast<long long>(done->env_steps), done->dir.string().c_str());
      finished = true;
      return std::nullopt;
    }
    dir = done->dir;
  }
  if (!dir) {
    std::fprintf(stderr, "pbac train: no interrupted run with this config in %s; starting a new "
                 "run\n", seed_dir.string().c_str());
  }
  return dir;
}

}  // namespace

// Checkpoints into the run folder at the cadence asked for, on SIGUSR1, and when a stop signal
// ends the run; the stop itself is polled by the trainer at its safe points.
class TrainingRun::CheckpointControl : public train::TrainControl {
 public:
  CheckpointControl(train::Trainer& trainer, RunWriter& writer, const core::CheckpointStore& store,
                    const nlohmann::json& config, int64_t every, core::SignalWatch& signals)
      : trainer_(trainer),
        writer_(writer),
        store_(store),
        config_(WithoutResumableKeys(config).dump()),
        every_(every),
        signals_(signals),
        last_(trainer.global_step()) {}

  bool StopRequested() override { return signals_.stop_signal() != 0; }
  bool CheckpointDue(int64_t step) override {
    return signals_.checkpoint_requested() || (every_ > 0 && step >= last_ + every_);
  }
  void Checkpoint(int64_t step) override { Save(step); }

  // The checkpoint of the trainer's current state, the writer's line counts and the config.
  fs::path Save(int64_t step) {
    core::CheckpointWriter w;
    trainer_.SaveState(w);
    core::AddValue(w, "run.writer", writer_.CurrentState());
    w.AddCopy("run.config", std::as_bytes(std::span(config_.data(), config_.size())));
    const std::string mujoco(vecenv::MujocoVersionString());
    w.AddCopy("run.mujoco", std::as_bytes(std::span(mujoco.data(), mujoco.size())));
    const std::string isa = kernels::KernelIsaSummary();
    w.AddCopy("run.isa", std::as_bytes(std::span(isa.data(), isa.size())));
    last_ = step;
    return store_.Save(w, step);
  }

 private:
  train::Trainer& trainer_;
  RunWriter& writer_;
  const core::CheckpointStore& store_;
  std::string config_;
  int64_t every_;
  core::SignalWatch& signals_;
  int64_t last_;
};

std::unique_ptr<TrainingRun> TrainingRun::Open(RunConfig& run, const nlohmann::json& config,
                                               const TrainingRunOptions& options) {
  bool finished = false;
  const std::optional<fs::path> resume_dir = ResumeFolder(run, config, options.resume, finished);
  if (finished) return nullptr;
  // Before any work: a folder another process writes is refused (exit 2, naming that process).
  std::optional<core::DirLock> resume_lock;
  if (resume_dir) {
    resume_lock.emplace(core::DirLock::Acquire(*resume_dir, "run folder"));
    RequireUnchangedModelFile(*resume_dir, "pbac train --resume", options.allow_changed_model);
  }
  std::unique_ptr<TrainingRun> training(new TrainingRun(run, config));
  if (options.space_check) {  // before allocating
    RequireCheckpointSpace(run, training->task_->spec(), run.result_path);
  }
  training->trainer_ = std::make_unique<train::Trainer>(training->task_, run.trainer, *run.model);
  training->OpenWriter(resume_dir, std::move(resume_lock), options.overwrite);
  return training;
}

TrainingRun::TrainingRun(RunConfig& run, const nlohmann::json& config)
    : run_(run), config_(config), pool_(run.threads),
      task_(vecenv::MakeTask(run.env_name, run.task_options)) {
  if (run.video_every > 0 && dynamic_cast<const vecenv::MujocoTask*>(task_.get()) == nullptr) {
    core::Fail(core::ErrorKind::kUsage, "logging.video_every = {}: {} has no MuJoCo model to "
               "render; expected 0", run.video_every, run.env_name);
  }
  // Memory before disk: a run too big for the machine is refused for that, whatever the disk.
  train::RequireTrainerMemory(*task_, run.trainer, *run.model);
}

TrainingRun::~TrainingRun() = default;

void TrainingRun::OpenWriter(const std::optional<fs::path>& resume_dir,
                             std::optional<core::DirLock> resume_lock, bool overwrite) {
  nlohmann::json provenance = provenance::Collect(run_.threads);
  if (!run_.model_file.empty()) provenance["model_file"] = ModelFileRecord(run_.model_file);
  const RunInfo info{run_.env_name,           run_.model_name,
                     static_cast<uint64_t>(run_.seed), config_,
                     provenance,              trainer_->agent().MetricNames(),
                     run_.trainer.diagnostics, task_->spec().coverage,
                     task_->spec().has_success};
  if (!resume_dir) {
    writer_.emplace(run_.result_path, info, run_.log_every_updates, overwrite);
  } else {
    const core::CheckpointStore store(*resume_dir / "checkpoints", run_.keep_checkpoints);
    const core::CheckpointStore::Found found = store.FindNewestValid();
    for (const std::string& why : found.refused) {
      std::fprintf(stderr, "pbac train: skipping a damaged checkpoint: %s\n", why.c_str());
    }
    if (!found.path) {
      core::Fail(core::ErrorKind::kInputData, "cannot resume {}: no valid checkpoint in {}",
                 resume_dir->string(), store.dir().string());
    }
    const core::CheckpointReader reader = core::CheckpointReader::Open(*found.path);
    const nlohmann::json saved_config =
        nlohmann::json::parse(SectionText(reader, "run.config"), nullptr, false);
    const std::vector<std::string> diff = ConfigDifferences(saved_config, config_);
    if (!diff.empty()) {
      core::Fail(core::ErrorKind::kUsage, "checkpoint {} was written with another config: {}",
                 found.path->string(), core::JoinComma(diff));
    }
    const std::string mujoco = SectionText(reader, "run.mujoco");
    // Checkpoints from before the ISA was recorded ran Eigen's AVX2 GEMM: not these bits either.
    const std::string isa = reader.Has("run.isa") ? SectionText(reader, "run.isa")
                                                  : "an unrecorded ISA (Eigen GEMM)";
    const std::string this_isa = kernels::KernelIsaSummary();
    if (isa != this_isa) {
      std::fprintf(stderr,
                   "pbac train: warning: the checkpoint was computed with %s, this process uses "
                   "%s: the resumed run is no longer bit-identical to an uninterrupted one\n",
                   isa.c_str(), this_isa.c_str());
    }
    const int approximate = trainer_->LoadState(reader);
    if (mujoco != vecenv::MujocoVersionString() || approximate > 0) {
      std::fprintf(stderr,
                   "pbac train: warning: the checkpoint was written by %s, this is %s (%d env(s) "
                   "rebuilt approximately): the resumed run is no longer bit-identical to an "
                   "uninterrupted one\n",
                   mujoco.c_str(), std::string(vecenv::MujocoVersionString()).c_str(), approximate);
    }
    // Before the resume rewrites config.json with this build's provenance.
    const std::string run_build = RunBuildName(*resume_dir);
    const std::string this_build = provenance::BuildName(provenance);
    if (run_build != this_build) {
      std::fprintf(stderr,
                   "pbac train: warning: the run was last written by pbac %s, this is pbac %s: "
                   "where the two compute differently, the resumed run is no longer bit-identical "
                   "to an uninterrupted one\n",
                   run_build.c_str(), this_build.c_str());
    }
    writer_.emplace(RunWriter::Resume(*resume_dir, std::move(*resume_lock), info,
                                      run_.log_every_updates,
                                      core::ReadValue<RunWriter::State>(reader, "run.writer")));
    std::fprintf(stderr, "pbac train: resuming %s from step %lld (%s)\n",
                 resume_dir->string().c_str(), static_cast<long long>(trainer_->global_step()),
                 found.path->filename().string().c_str());
  }
  store_.emplace(writer_->dir() / "checkpoints", run_.keep_checkpoints);
  signals_.emplace();
  control_ = std::make_unique<CheckpointControl>(*trainer_, *writer_, *store_, config_,
                                                 run_.checkpoint_every, *signals_);
  sinks_.Add(&*writer_);
}

TrainingRun::End TrainingRun::Run() {
  std::fprintf(stderr, "pbac train: %s, %s, seed %lld, %d threads -> %s\n", run_.env_name.c_str(),
               run_.model_name.c_str(), static_cast<long long>(run_.seed), run_.threads,
               writer_->dir().string().c_str());
  End end;
  end.result = trainer_->Run(pool_, &sinks_, nullptr, control_.get());
  end.checkpoint = control_->Save(end.result.env_steps);
  if (end.result.stopped) {
    end.stop_signal = signals_->stop_signal();
    return end;
  }
  modelio::ExportAgent(trainer_->agent(), writer_->dir() / "final_model.safetensors",
                       {{"env", run_.env_name}, {"algo", run_.model_name}});
  end.summary = writer_->Finish(end.result);
  return end;
}

}  // namespace pbac::run
