#include "apps/pbac/train_command.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "agents/train/provenance.h"
#include "agents/train/run_config.h"
#include "agents/train/run_writer.h"
#include "agents/train/safetensors.h"
#include "agents/train/statistics.h"
#include "agents/train/trainer.h"
#include "core/cpu_features.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/settings.h"
#include "vecenv/mujoco_model.h"
#include "vecenv/registry.h"

namespace pbac::app {
namespace {

// A one-line bar on a terminal (redrawn at most 5 times a second), plain lines at each
// evaluation otherwise. Writes to stderr.
class ProgressSink : public train::TrainSink {
 public:
  ProgressSink(int64_t total_steps, bool enabled)
      : total_(total_steps), enabled_(enabled), terminal_(isatty(STDERR_FILENO) != 0),
        start_(Clock::now()), last_draw_(start_) {}

  void OnEpisode(const train::EpisodeRecord& e) override { Draw(e.global_step, false); }
  void OnUpdate(int64_t step, int64_t, const agents::PbacUpdateMetrics&) override {
    Draw(step, false);
  }
  void OnEval(const train::EvalRecord& e) override {
    last_eval_ = e.mean_return();
    has_eval_ = true;
    Draw(e.global_step, true);
  }
  void Finish() {
    if (enabled_ && terminal_) std::fputc('\n', stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  void Draw(int64_t step, bool eval) {
    if (!enabled_) return;
    const auto now = Clock::now();
    if (terminal_ && !eval && now - last_draw_ < std::chrono::milliseconds(200)) return;
    if (!terminal_ && !eval) return;
    last_draw_ = now;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double sps = elapsed > 0 ? static_cast<double>(step) / elapsed : 0.0;
    const double eta = sps > 0 ? static_cast<double>(total_ - step) / sps : 0.0;
    const double fraction = static_cast<double>(step) / static_cast<double>(total_);
    const std::string eval_text = has_eval_ ? fmt::format("last eval {:.1f}", last_eval_) : "";
    if (terminal_) {
      constexpr int kWidth = 30;
      const int filled = static_cast<int>(fraction * kWidth);
      std::fprintf(stderr, "\r[%s%s] %lld/%lld steps  %.0f steps/s  ETA %d:%02d  %s   ",
                   std::string(filled, '#').c_str(), std::string(kWidth - filled, '.').c_str(),
                   static_cast<long long>(step), static_cast<long long>(total_), sps,
                   static_cast<int>(eta) / 60, static_cast<int>(eta) % 60, eval_text.c_str());
    } else {
      std::fprintf(stderr, "step %lld/%lld (%.0f%%), %.0f steps/s, ETA %.0f s, %s\n",
                   static_cast<long long>(step), static_cast<long long>(total_), 100 * fraction,
                   sps, eta, eval_text.c_str());
    }
    std::fflush(stderr);
  }

  int64_t total_;
  bool enabled_, terminal_;
  Clock::time_point start_, last_draw_;
  double last_eval_ = 0.0;
  bool has_eval_ = false;
};

}  // namespace

int RunTrainCommand(const std::vector<std::string>& args) {
  std::string config_path;
  std::vector<std::string> flags;
  bool help_keys = false;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--config") {
      if (i + 1 >= args.size()) {
        core::Fail(core::ErrorKind::kUsage, "--config is missing its value; expected a TOML file");
      }
      config_path = args[++i];
    } else if (args[i].rfind("--config=", 0) == 0) {
      config_path = args[i].substr(9);
    } else if (args[i] == "--help-keys") {
      help_keys = true;
    } else {
      flags.push_back(args[i]);
    }
  }
  train::RunConfig run;
  core::Settings settings;
  train::RegisterRunSettings(settings, run);
  if (help_keys) {
    std::fputs(settings.HelpText().c_str(), stdout);
    return 0;
  }
  if (!config_path.empty()) settings.LoadTomlFile(config_path);
  settings.ApplyFlags(flags);
  run.Validate();

  core::ThreadPool pool(run.threads);
  const auto task = vecenv::MakeTask(run.env_name, run.task_options);
  train::Trainer trainer(task, run.trainer, run.pbac);
  const train::RunInfo info{run.env_name, run.model_name, static_cast<uint64_t>(run.seed),
                            settings.ToJson(), train::Provenance(run.threads)};
  train::RunWriter writer(run.result_path, info, run.log_every_updates);
  ProgressSink progress(run.trainer.total_timesteps, run.progress);
  train::MultiSink sinks;
  sinks.Add(&writer);
  sinks.Add(&progress);
  std::fprintf(stderr, "pbac train: %s, %s, seed %lld, %d threads -> %s\n", run.env_name.c_str(),
               run.model_name.c_str(), static_cast<long long>(run.seed), run.threads,
               writer.dir().string().c_str());
  const train::TrainResult result = trainer.Run(pool, &sinks);
  progress.Finish();
  train::ExportPbac(trainer.agent(), writer.dir() / "final_model.safetensors",
                    {{"env", run.env_name}, {"algo", run.model_name}});
  const nlohmann::json summary = writer.Finish(result);
  std::printf("%s\n", summary.dump(2).c_str());
  std::printf("run folder: %s\n", writer.dir().string().c_str());
  return 0;
}

}  // namespace pbac::app
