#include "apps/pbac/model_commands.h"

#include <cstdio>
#include <filesystem>
#include <memory>

#include <nlohmann/json.hpp>

#include "run/model_file_record.h"
#include "run/run_config.h"
#include "modelio/agent_export.h"
#include "agents/train/statistics.h"
#include "run/trained_run.h"
#include "agents/train/trainer.h"
#include "apps/pbac/eval_actions.h"
#include "core/config.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "vecenv/registry.h"

namespace pbac::app {

namespace fs = std::filesystem;

void SayWhich(const char* command, const run::ModelSource& source) {
  for (const std::string& why : source.skipped) {
    std::fprintf(stderr, "pbac: skipping a damaged checkpoint: %s\n", why.c_str());
  }
  std::fprintf(stderr, "pbac %s: using %s %s\n", command,
               source.checkpoint ? "checkpoint" : "final model", source.path.string().c_str());
}

int RunEvalCommand(const EvalArgs& args) {
  run::RunConfig run = run::LoadRunConfig(args.model.run_dir);
  run::RequireUnchangedModelFile(args.model.run_dir, "pbac eval", args.model.allow_changed_model);
  if (args.episodes) {  // the same range and message as training.eval_episodes
    core::RequireConfig(*args.episodes >= 1 && *args.episodes <= 1000, "--episodes", *args.episodes,
                        "an integer in [1, 1000]");
    run.trainer.eval_episodes = *args.episodes;
  }
  if (args.threads) {
    core::ThreadPool::RequireValidThreadCount("--threads", *args.threads);
    run.threads = *args.threads;
  }
  if (args.seed) {
    core::RequireConfig(*args.seed >= 0, "--seed", *args.seed, "an integer >= 0");
    run.seed = *args.seed;
    run.trainer.seed = static_cast<uint64_t>(*args.seed);
  }
  std::optional<ObservationRows> observations;  // read, or refused, before any model is loaded
  if (args.observations) {
    const int obs_dim = vecenv::MakeTask(run.env_name, run.task_options)->spec().obs_dim;
    observations = ReadObservationsCsv(*args.observations, obs_dim);
  }
  const run::ModelSource source = run::ChooseModel(args.model.run_dir, args.model.checkpoint);
  core::ThreadPool pool(run.threads);
  auto trainer = run::LoadTrainedRun(args.model.run_dir, run, source);
  SayWhich("eval", source);
  if (observations) {
    return PrintEvalActions(trainer->agent(), pool, *observations, run.trainer.eval_episodes);
  }
  const train::EvalRecord eval = trainer->Evaluate(pool, run.trainer.total_timesteps);
  const nlohmann::json out{{"run", args.model.run_dir},
                           {"env", run.env_name},
                           {"model", source.path.string()},
                           {"seed", run.seed},
                           {"episodes", eval.returns.size()},
                           {"mean_return", eval.mean_return()},
                           {"iqm_return", train::InterquartileMean(eval.returns)},
                           {"returns", eval.returns},
                           {"lengths", eval.lengths}};
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

int RunExportCommand(const ModelArgs& args, const std::string& out_path) {
  if (!out_path.empty()) core::RequireOutputFile("--out", out_path);
  run::RunConfig run = run::LoadRunConfig(args.run_dir);
  run::RequireUnchangedModelFile(args.run_dir, "pbac export", args.allow_changed_model);
  const run::ModelSource source = run::ChooseModel(args.run_dir, args.checkpoint);
  auto trainer = run::LoadTrainedRun(args.run_dir, run, source);
  SayWhich("export", source);
  const fs::path out = out_path.empty() ? fs::path(args.run_dir) / "model.safetensors" : fs::path(out_path);
  modelio::ExportAgent(trainer->agent(), out, {{"env", run.env_name}, {"algo", run.model_name}});
  std::printf("wrote %s\n", out.string().c_str());
  return 0;
}

}  // namespace pbac::app
