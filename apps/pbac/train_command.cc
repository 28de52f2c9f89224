#include "apps/pbac/train_command.h"

#include <cstdio>
#include <optional>
#include <string>

#include "apps/pbac/progress.h"
#include "apps/pbac/train_help.h"
#include "apps/pbac/training_video.h"
#include "core/error.h"
#include "core/paths.h"
#include "core/settings.h"
#include "core/signals.h"
#include "report/report.h"
#include "report/run_data.h"
#include "run/run_config.h"
#include "run/training_run.h"
#include "vecenv/mujoco_task.h"

namespace pbac::app {

int RunTrainCommand(const TrainArgs& args) {
  if (args.help) {  // usage, sections, the most used keys with their defaults, the train flags
    std::fputs(TrainHelpText(args.keys).c_str(), stdout);
    return 0;
  }
  run::RunConfig run;
  core::Settings settings;
  run::LoadRunSettings(settings, run, args.config_path, args.keys);
  if (args.help_keys) {  // every key of the algorithm chosen (model.name), with its default
    std::fputs(settings.HelpText().c_str(), stdout);
    return 0;
  }
  run.Validate();
  core::RequireOutputFolder("logging.result_path", run.result_path);
  const nlohmann::json config = settings.ToJson();

  const auto training = run::TrainingRun::Open(run, config, args.options);
  if (!training) return 0;  // --resume auto: the run with this config is already finished
  ProgressSink progress({.total_steps = run.trainer.total_timesteps,
                         .warmup_steps = run.trainer.warmup_steps,
                         .eval_every = run.trainer.eval_frequency},
                        run.progress, run.progress_every_s);
  training->AddSink(&progress);
  std::optional<TrainingVideoSink> video;
  if (run.video_every > 0) {  // TrainingRun::Open checked that the task has a MuJoCo model
    const int64_t every = run.video_every, step = training->trainer().global_step();
    video.emplace(dynamic_cast<const vecenv::MujocoTask&>(training->task()),
                  training->dir() / "videos", every, (step + every - 1) / every * every);
    training->AddSink(&*video);
  }
  const run::TrainingRun::End end = training->Run();
  progress.Finish();
  if (end.stop_signal != 0) {
    std::fprintf(stderr,
                 "pbac train: stopped by signal %d at step %lld; checkpoint %s; continue with "
                 "the same command and --resume auto\n",
                 end.stop_signal, static_cast<long long>(end.result.env_steps),
                 end.checkpoint.string().c_str());
    return core::SignalWatch::ExitCodeFor(end.stop_signal);
  }
  if (end.result.solved) {
    std::fprintf(stderr,
                 "pbac train: solved: %d consecutive evaluations at success rate 1, the first at "
                 "step %lld; stopping at step %lld (training.stop_when_solved)\n",
                 run.trainer.stop_when_solved, static_cast<long long>(end.result.solved_step),
                 static_cast<long long>(end.result.env_steps));
  }
  try {  // a figure is a convenience: a machine without matplotlib still finishes the run
    report::WriteRunCurves(report::ReadRun(training->dir()), training->dir() / "curves.png");
  } catch (const core::Error& e) {
    std::fprintf(stderr, "pbac train: warning: curves.png not drawn: %s\n", e.what());
  }
  std::printf("%s\n", end.summary.dump(2).c_str());
  std::printf("run folder: %s\n", training->dir().string().c_str());
  return 0;
}

}  // namespace pbac::app
