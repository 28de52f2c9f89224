#include "apps/pbac/model_commands.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "agents/train/model_file_record.h"
#include "agents/train/run_config.h"
#include "agents/train/run_resume.h"
#include "agents/train/safetensors.h"
#include "agents/train/statistics.h"
#include "agents/train/trainer.h"
#include "apps/pbac/eval_actions.h"
#include "core/checkpoint_file.h"
#include "core/checkpoint_store.h"
#include "core/config.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/paths.h"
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

// Where the weights come from: the final model, or a checkpoint (see the header).
struct ModelSource {
  fs::path path;
  bool checkpoint = false;
};

fs::path NewestCheckpoint(const fs::path& dir, bool unfinished) {
  const core::CheckpointStore store(dir / "checkpoints", 1);
  const core::CheckpointStore::Found found = store.FindNewestValid();
  for (const std::string& why : found.refused) {
    std::fprintf(stderr, "pbac: skipping a damaged checkpoint: %s\n", why.c_str());
  }
  if (!found.path) {
    if (unfinished) {
      core::Fail(core::ErrorKind::kInputData,
                 "run {} is unfinished: it has no final_model.safetensors and no valid checkpoint "
                 "in {} (continue it with its pbac train command and --resume auto)",
                 dir.string(), store.dir().string());
    }
    core::Fail(core::ErrorKind::kInputData, "run {} has no valid checkpoint in {}", dir.string(),
               store.dir().string());
  }
  return *found.path;
}

ModelSource ChooseModel(const ModelArgs& args) {
  const fs::path dir = args.run_dir;
  if (args.checkpoint.empty()) {
    const fs::path final_model = dir / "final_model.safetensors";
    if (fs::exists(final_model)) return {final_model, false};
    return {NewestCheckpoint(dir, /*unfinished=*/true), true};
  }
  if (args.checkpoint == "latest") return {NewestCheckpoint(dir, false), true};
  if (!fs::is_regular_file(args.checkpoint)) {
    core::Fail(core::ErrorKind::kUsage, "--checkpoint {}: no such file (expected latest or the path "
               "of a checkpoint, e.g. {}/checkpoints/ckpt_000000050000.pbac)", args.checkpoint,
               dir.string());
  }
  return {args.checkpoint, true};
}

// Copies every network and array of Agent::Export (the weights only) between two agents of one
// configuration, which may differ in what is not a weight (e.g. the number of evaluation envs).
void CopyWeights(agents::Agent& from, agents::Agent& to) {
  const agents::ExportLayout a = from.Export(), b = to.Export();
  PBAC_CHECK(a.networks.size() == b.networks.size() && a.arrays.size() == b.arrays.size(),
             "weights of {} and {} differ in layout", a.algorithm, b.algorithm);
  for (size_t i = 0; i < a.networks.size(); ++i) {
    PBAC_CHECK(a.networks[i].params.size() == b.networks[i].params.size(), "network {}", a.networks[i].name);
    std::copy(a.networks[i].params.begin(), a.networks[i].params.end(), b.networks[i].params.begin());
  }
  for (size_t i = 0; i < a.arrays.size(); ++i) {
    PBAC_CHECK(a.arrays[i].values.size() == b.arrays[i].values.size(), "array {}", a.arrays[i].name);
    std::copy(a.arrays[i].values.begin(), a.arrays[i].values.end(), b.arrays[i].values.begin());
  }
}

// A trainer for `run` with the chosen weights loaded (no training happens). A checkpoint holds
// the agent's whole state, shaped by the run as it was saved (`saved`): it is loaded into an
// agent of that shape and its weights copied over.
std::unique_ptr<train::Trainer> LoadTrainedRun(const fs::path& dir, train::RunConfig& run,
                                               train::RunConfig& saved, const ModelSource& source) {
  run.trainer.buffer_size = run.model->batch_size();  // evaluation stores no transitions
  auto task = vecenv::MakeTask(run.env_name, run.task_options);
  auto trainer = std::make_unique<train::Trainer>(task, run.trainer, *run.model);
  if (!source.checkpoint) {
    train::ImportAgent(trainer->agent(), source.path);
    return trainer;
  }
  saved.trainer.buffer_size = saved.model->batch_size();
  train::Trainer loader(task, saved.trainer, *saved.model);
  const core::CheckpointReader reader = core::CheckpointReader::Open(source.path);
  const std::vector<std::byte> config_bytes = reader.ReadAll("run.config");
  const nlohmann::json saved_config =
      nlohmann::json::parse(std::string(reinterpret_cast<const char*>(config_bytes.data()), config_bytes.size()),
                            nullptr, /*allow_exceptions=*/false);
  if (saved_config.is_discarded()) {
    core::Fail(core::ErrorKind::kInputData, "checkpoint {}: its run.config is not JSON", source.path.string());
  }
  const std::vector<std::string> diff =
      train::ConfigDifferences(saved_config, train::WithoutResumableKeys(train::ReadRunConfig(dir)));
  if (!diff.empty()) {
    core::Fail(core::ErrorKind::kInputData, "checkpoint {} belongs to another configuration than run "
               "{}: {}", source.path.string(), dir.string(), diff.front());
  }
  loader.agent().LoadState(reader, "agent");
  CopyWeights(loader.agent(), trainer->agent());
  return trainer;
}

void SayWhich(const char* command, const ModelSource& source) {
  std::fprintf(stderr, "pbac %s: using %s %s\n", command,
               source.checkpoint ? "checkpoint" : "final model", source.path.string().c_str());
}

}  // namespace

int RunEvalCommand(const EvalArgs& args) {
  train::RunConfig run = LoadRunConfig(args.model.run_dir);
  train::RunConfig saved = LoadRunConfig(args.model.run_dir);
  train::RequireUnchangedModelFile(args.model.run_dir, "pbac eval", args.model.allow_changed_model);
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
  const ModelSource source = ChooseModel(args.model);
  core::ThreadPool pool(run.threads);
  auto trainer = LoadTrainedRun(args.model.run_dir, run, saved, source);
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
  train::RunConfig run = LoadRunConfig(args.run_dir);
  train::RunConfig saved = LoadRunConfig(args.run_dir);
  train::RequireUnchangedModelFile(args.run_dir, "pbac export", args.allow_changed_model);
  const ModelSource source = ChooseModel(args);
  auto trainer = LoadTrainedRun(args.run_dir, run, saved, source);
  SayWhich("export", source);
  const fs::path out = out_path.empty() ? fs::path(args.run_dir) / "model.safetensors" : fs::path(out_path);
  train::ExportAgent(trainer->agent(), out, {{"env", run.env_name}, {"algo", run.model_name}});
  std::printf("wrote %s\n", out.string().c_str());
  return 0;
}

}  // namespace pbac::app
