#include "apps/pbac/train_command.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "agents/train/model_file_record.h"
#include "agents/train/provenance.h"
#include "kernels/gemm.h"
#include "agents/replay_buffer.h"
#include "agents/train/run_config.h"
#include "agents/train/run_resume.h"
#include "agents/train/run_writer.h"
#include "agents/train/safetensors.h"
#include "agents/train/statistics.h"
#include "agents/train/trainer.h"
#include "apps/pbac/progress.h"
#include "apps/pbac/training_video.h"
#include "apps/pbac/train_help.h"
#include "core/checkpoint_store.h"
#include "core/cpu_features.h"
#include "core/dir_lock.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "core/settings.h"
#include "core/signals.h"
#include "core/strings.h"
#include "report/report.h"
#include "report/run_data.h"
#include "vecenv/mujoco_model.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"

namespace pbac::app {
namespace {

// Checkpoints into the run folder at the cadence asked for, on SIGUSR1, and when a stop
// signal ends the run; the stop itself is polled by the trainer at its safe points.
class CheckpointControl : public train::TrainControl {
 public:
  CheckpointControl(train::Trainer& trainer, train::RunWriter& writer,
                    const core::CheckpointStore& store, const nlohmann::json& config,
                    int64_t every, core::SignalWatch& signals)
      : trainer_(trainer),
        writer_(writer),
        store_(store),
        config_(train::WithoutResumableKeys(config).dump()),
        every_(every),
        signals_(signals), last_(trainer.global_step()) {}

  bool StopRequested() override { return signals_.stop_signal() != 0; }
  bool CheckpointDue(int64_t step) override {
    return signals_.checkpoint_requested() || (every_ > 0 && step >= last_ + every_);
  }
  void Checkpoint(int64_t step) override { Save(step); }

  // The checkpoint of the trainer's current state, the writer's line counts and the config.
  std::filesystem::path Save(int64_t step) {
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
  train::RunWriter& writer_;
  const core::CheckpointStore& store_;
  std::string config_;
  int64_t every_;
  core::SignalWatch& signals_;
  int64_t last_;
};

std::string SectionText(const core::CheckpointReader& r, const char* name) {
  const std::vector<std::byte> bytes = r.ReadAll(name);
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
}

// F2: room for keep_checkpoints + 1 checkpoints of a full replay buffer (the +1 is the one
// being written before the oldest goes).
void RequireCheckpointSpace(const train::RunConfig& run, const vecenv::TaskSpec& spec,
                            const std::filesystem::path& dir) {
  const int64_t replay = agents::ReplayBuffer::BytesNeeded(
      {.capacity = run.trainer.buffer_size, .obs_dim = spec.obs_dim, .act_dim = spec.act_dim});
  constexpr double kNetworksAndStateBytes = 64e6;  // networks, Adam moments, envs: generous
  const double one = static_cast<double>(replay) + kNetworksAndStateBytes;
  const double needed = one * (run.keep_checkpoints + 1);
  // The nearest existing folder on the way to `dir` tells the file system's free space.
  std::filesystem::path probe = std::filesystem::absolute(dir);
  std::error_code ec;
  while (!std::filesystem::exists(probe, ec) && probe.has_parent_path() &&
         probe != probe.parent_path()) {
    probe = probe.parent_path();
  }
  const auto space = std::filesystem::space(probe, ec);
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

}  // namespace

int RunTrainCommand(const std::vector<std::string>& args) {
  std::string config_path, resume = "never";
  std::vector<std::string> flags;
  bool help = false, help_keys = false, space_check = true, overwrite = false;
  bool allow_changed_model = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const auto value_of = [&](const char* flag, std::string& out) {
      const std::string prefix = std::string(flag) + "=";
      if (args[i] == flag) {
        if (i + 1 >= args.size()) {
          core::Fail(core::ErrorKind::kUsage, "{} is missing its value", flag);
        }
        out = args[++i];
        return true;
      }
      if (args[i].rfind(prefix, 0) == 0) {
        out = args[i].substr(prefix.size());
        return true;
      }
      return false;
    };
    if (value_of("--config", config_path) || value_of("--resume", resume)) continue;
    if (args[i] == "--help" || args[i] == "-h") {
      help = true;
    } else if (args[i] == "--help-keys") {
      help_keys = true;
    } else if (args[i] == "--no-space-check") {
      space_check = false;
    } else if (args[i] == "--overwrite") {
      overwrite = true;
    } else if (args[i] == "--allow-changed-model") {
      allow_changed_model = true;
    } else {
      flags.push_back(args[i]);
    }
  }
  if (help) {  // usage, sections, the most used keys with their defaults, the train flags
    std::fputs(TrainHelpText(flags).c_str(), stdout);
    return 0;
  }
  train::RunConfig run;
  core::Settings settings;
  train::LoadRunSettings(settings, run, config_path, flags);
  if (help_keys) {  // the keys of the algorithm chosen (model.name), with the values given
    std::fputs(settings.HelpText().c_str(), stdout);
    return 0;
  }
  run.Validate();
  core::RequireOutputFolder("logging.result_path", run.result_path);
  const nlohmann::json config = settings.ToJson();

  // Which run folder, if any, this command continues.
  std::optional<std::filesystem::path> resume_dir;
  const std::filesystem::path seed_dir = std::filesystem::path(run.result_path) / run.env_name /
                                         run.model_name / fmt::format("seed_{:03d}", run.seed);
  if (resume == "auto") {
    // The newest run with this config decides: an interrupted one continues; a finished one is
    // done, unless this command asks for more steps, which continues it.
    resume_dir = train::FindResumableRun(seed_dir, config);
    const std::optional<train::FinishedRun> finished = train::FindFinishedRun(seed_dir, config);
    if (finished && (!resume_dir || finished->dir.filename() > resume_dir->filename())) {
      if (finished->solved) {  // training.stop_when_solved ended it: more steps change nothing
        std::fprintf(stderr, "pbac train: the run with this config is finished: it was solved "
                     "(training.stop_when_solved) at %lld env steps: %s; nothing to do\n",
                     static_cast<long long>(finished->env_steps), finished->dir.string().c_str());
        return 0;
      }
      if (finished->env_steps >= run.trainer.total_timesteps) {
        std::fprintf(stderr, "pbac train: the run with this config is finished (%lld env steps): "
                     "%s; nothing to do (a larger --total-timesteps continues it)\n",
                     static_cast<long long>(finished->env_steps), finished->dir.string().c_str());
        return 0;
      }
      resume_dir = finished->dir;
    }
    if (!resume_dir) {
      std::fprintf(stderr, "pbac train: no interrupted run with this config in %s; starting a "
                           "new run\n", seed_dir.string().c_str());
    }
  } else if (resume != "never") {
    std::filesystem::path dir = resume;
    if (std::filesystem::is_regular_file(dir)) dir = dir.parent_path().parent_path();  // a ckpt
    const std::vector<std::string> diff = train::ConfigDifferences(train::ReadRunConfig(dir), config);
    if (!diff.empty()) {
      core::Fail(core::ErrorKind::kUsage,
                 "--resume {}: the config differs from the run's in {} key(s): {} (only "
                 "training.max_steps, system.threads and logging.* may change)",
                 resume, diff.size(), core::JoinComma(diff));
    }
    resume_dir = dir;
  }

  // Before any work: a folder another process writes is refused (exit 2, naming that process).
  std::optional<core::DirLock> resume_lock;
  if (resume_dir) {
    resume_lock.emplace(core::DirLock::Acquire(*resume_dir, "run folder"));
    train::RequireUnchangedModelFile(*resume_dir, "pbac train --resume", allow_changed_model);
  }

  core::ThreadPool pool(run.threads);
  const auto task = vecenv::MakeTask(run.env_name, run.task_options);
  const auto* mujoco_task = dynamic_cast<const vecenv::MujocoTask*>(task.get());
  if (run.video_every > 0 && mujoco_task == nullptr) {
    core::Fail(core::ErrorKind::kUsage, "logging.video_every = {}: {} has no MuJoCo model to "
               "render; expected 0", run.video_every, run.env_name);
  }
  // Memory before disk: a run too big for the machine is refused for that, whatever the disk.
  train::RequireTrainerMemory(*task, run.trainer, *run.model);
  if (space_check) RequireCheckpointSpace(run, task->spec(), run.result_path);  // before allocating
  train::Trainer trainer(task, run.trainer, *run.model);
  nlohmann::json provenance = train::Provenance(run.threads);
  if (!run.model_file.empty()) provenance["model_file"] = train::ModelFileRecord(run.model_file);
  const train::RunInfo info{run.env_name,           run.model_name,
                            static_cast<uint64_t>(run.seed), config,
                            provenance,                      trainer.agent().MetricNames(),
                            run.trainer.diagnostics,         task->spec().coverage,
                            task->spec().has_success};
  std::optional<train::RunWriter> writer;
  if (resume_dir) {
    const core::CheckpointStore store(*resume_dir / "checkpoints", run.keep_checkpoints);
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
    const std::vector<std::string> diff = train::ConfigDifferences(saved_config, config);
    if (!diff.empty()) {
      core::Fail(core::ErrorKind::kUsage,
                 "checkpoint {} was written with another config: {}", found.path->string(),
                 core::JoinComma(diff));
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
    const int approximate = trainer.LoadState(reader);
    if (mujoco != vecenv::MujocoVersionString() || approximate > 0) {
      std::fprintf(stderr,
                   "pbac train: warning: the checkpoint was written by %s, this is %s (%d env(s) "
                   "rebuilt approximately): the resumed run is no longer bit-identical to an "
                   "uninterrupted one\n",
                   mujoco.c_str(), std::string(vecenv::MujocoVersionString()).c_str(), approximate);
    }
    // Before the resume rewrites config.json with this build's provenance.
    const std::string run_build = train::RunBuildName(*resume_dir);
    const std::string this_build = train::BuildName(provenance);
    if (run_build != this_build) {
      std::fprintf(stderr,
                   "pbac train: warning: the run was last written by pbac %s, this is pbac %s: "
                   "where the two compute differently, the resumed run is no longer bit-identical "
                   "to an uninterrupted one\n",
                   run_build.c_str(), this_build.c_str());
    }
    writer.emplace(train::RunWriter::Resume(*resume_dir, std::move(*resume_lock), info,
                                            run.log_every_updates,
                                            core::ReadValue<train::RunWriter::State>(reader, "run.writer")));
    std::fprintf(stderr, "pbac train: resuming %s from step %lld (%s)\n",
                 resume_dir->string().c_str(), static_cast<long long>(trainer.global_step()),
                 found.path->filename().string().c_str());
  } else {
    writer.emplace(run.result_path, info, run.log_every_updates, overwrite);
  }

  const core::CheckpointStore store(writer->dir() / "checkpoints", run.keep_checkpoints);
  core::SignalWatch signals;
  CheckpointControl control(trainer, *writer, store, config, run.checkpoint_every, signals);
  ProgressSink progress({.total_steps = run.trainer.total_timesteps,
                         .warmup_steps = run.trainer.warmup_steps,
                         .eval_every = run.trainer.eval_frequency},
                        run.progress, run.progress_every_s);
  train::MultiSink sinks;
  sinks.Add(&*writer);
  sinks.Add(&progress);
  std::optional<TrainingVideoSink> video;
  if (run.video_every > 0) {
    const int64_t every = run.video_every, step = trainer.global_step();
    video.emplace(*mujoco_task, writer->dir() / "videos", every, (step + every - 1) / every * every);
    sinks.Add(&*video);
  }
  std::fprintf(stderr, "pbac train: %s, %s, seed %lld, %d threads -> %s\n", run.env_name.c_str(),
               run.model_name.c_str(), static_cast<long long>(run.seed), run.threads,
               writer->dir().string().c_str());
  const train::TrainResult result = trainer.Run(pool, &sinks, nullptr, &control);
  progress.Finish();
  const std::filesystem::path checkpoint = control.Save(result.env_steps);
  if (result.stopped) {
    const int sig = signals.stop_signal();
    std::fprintf(stderr,
                 "pbac train: stopped by signal %d at step %lld; checkpoint %s; continue with "
                 "the same command and --resume auto\n",
                 sig, static_cast<long long>(result.env_steps), checkpoint.string().c_str());
    return core::SignalWatch::ExitCodeFor(sig);
  }
  if (result.solved) {
    std::fprintf(stderr,
                 "pbac train: solved: %d consecutive evaluations at success rate 1, the first at "
                 "step %lld; stopping at step %lld (training.stop_when_solved)\n",
                 run.trainer.stop_when_solved, static_cast<long long>(result.solved_step),
                 static_cast<long long>(result.env_steps));
  }
  train::ExportAgent(trainer.agent(), writer->dir() / "final_model.safetensors",
                    {{"env", run.env_name}, {"algo", run.model_name}});
  const nlohmann::json summary = writer->Finish(result);
  try {  // a figure is a convenience: a machine without matplotlib still finishes the run
    report::WriteRunCurves(report::ReadRun(writer->dir()), writer->dir() / "curves.png");
  } catch (const core::Error& e) {
    std::fprintf(stderr, "pbac train: warning: curves.png not drawn: %s\n", e.what());
  }
  std::printf("%s\n", summary.dump(2).c_str());
  std::printf("run folder: %s\n", writer->dir().string().c_str());
  return 0;
}

}  // namespace pbac::app
