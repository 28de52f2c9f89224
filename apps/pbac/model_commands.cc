#include "apps/pbac/model_commands.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "agents/train/run_config.h"
#include "agents/train/safetensors.h"
#include "agents/train/statistics.h"
#include "agents/train/trainer.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/settings.h"
#include "vecenv/registry.h"

namespace pbac::app {
namespace {

namespace fs = std::filesystem;

// The RunConfig saved in DIR/config.json.
train::RunConfig LoadRunConfig(const fs::path& dir) {
  const fs::path path = dir / "config.json";
  std::ifstream in(path);
  if (!in) {
    core::Fail(core::ErrorKind::kInputData, "{}: cannot read the run's config (is {} a run folder?)",
               path.string(), dir.string());
  }
  nlohmann::json saved;
  try {
    saved = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    core::Fail(core::ErrorKind::kInputData, "{}: invalid JSON: {}", path.string(), e.what());
  }
  if (!saved.contains("config") || !saved["config"].is_object()) {
    core::Fail(core::ErrorKind::kInputData, "{}: no \"config\" object", path.string());
  }
  train::RunConfig run;
  core::Settings settings;
  try {
    train::LoadRunSettings(settings, run, "", train::FlagsFromConfigJson(saved["config"]));
    run.Validate();
  } catch (core::Error& e) {
    throw core::Error(core::ErrorKind::kInputData, fmt::format("{}: {}", path.string(), e.what()));
  }
  return run;
}

// A trainer for the saved run with its final weights loaded (no training happens).
std::unique_ptr<train::Trainer> LoadTrainedRun(const fs::path& dir, train::RunConfig& run) {
  run.trainer.buffer_size = run.model->batch_size();  // evaluation stores no transitions
  auto task = vecenv::MakeTask(run.env_name, run.task_options);
  auto trainer = std::make_unique<train::Trainer>(task, run.trainer, *run.model);
  train::ImportAgent(trainer->agent(), dir / "final_model.safetensors");
  return trainer;
}

}  // namespace

int RunEvalCommand(const std::string& run_dir, int episodes, int threads) {
  train::RunConfig run = LoadRunConfig(run_dir);
  if (episodes > 0) run.trainer.eval_episodes = episodes;
  if (threads > 0) run.threads = threads;
  core::ThreadPool pool(run.threads);
  auto trainer = LoadTrainedRun(run_dir, run);
  const train::EvalRecord eval = trainer->Evaluate(pool, run.trainer.total_timesteps);
  const nlohmann::json out{{"run", run_dir},
                           {"env", run.env_name},
                           {"episodes", eval.returns.size()},
                           {"mean_return", eval.mean_return()},
                           {"iqm_return", train::InterquartileMean(eval.returns)},
                           {"returns", eval.returns},
                           {"lengths", eval.lengths}};
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

int RunExportCommand(const std::string& run_dir, const std::string& out_path) {
  train::RunConfig run = LoadRunConfig(run_dir);
  auto trainer = LoadTrainedRun(run_dir, run);
  const fs::path out = out_path.empty() ? fs::path(run_dir) / "model.safetensors" : fs::path(out_path);
  train::ExportAgent(trainer->agent(), out, {{"env", run.env_name}, {"algo", run.model_name}});
  std::printf("wrote %s\n", out.string().c_str());
  return 0;
}

}  // namespace pbac::app
