#include "run/trained_run.h"

#include <algorithm>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "run/run_resume.h"
#include "modelio/agent_export.h"
#include "core/checkpoint_file.h"
#include "core/checkpoint_store.h"
#include "core/error.h"
#include "core/settings.h"
#include "vecenv/registry.h"

namespace pbac::run {

namespace fs = std::filesystem;

RunConfig LoadRunConfig(const fs::path& dir) {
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
  RunConfig run;
  core::Settings settings;
  try {
    LoadRunSettingsFromJson(settings, run, saved["config"], "its \"config\" object");
    run.Validate();
  } catch (core::Error& e) {
    throw core::Error(core::ErrorKind::kInputData, fmt::format("{}: {}", path.string(), e.what()));
  }
  return run;
}

namespace {

// The newest valid checkpoint of dir/checkpoints; the damaged ones passed over go to `skipped`.
fs::path NewestCheckpoint(const fs::path& dir, bool unfinished, std::vector<std::string>& skipped) {
  const core::CheckpointStore store(dir / "checkpoints", 1);
  const core::CheckpointStore::Found found = store.FindNewestValid();
  skipped = found.refused;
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

}  // namespace

ModelSource ChooseModel(const fs::path& dir, const std::string& checkpoint) {
  ModelSource source;
  if (checkpoint.empty()) {
    const fs::path final_model = dir / "final_model.safetensors";
    if (fs::exists(final_model)) {
      source.path = final_model;
      return source;
    }
    source.path = NewestCheckpoint(dir, /*unfinished=*/true, source.skipped);
  } else if (checkpoint == "latest") {
    source.path = NewestCheckpoint(dir, false, source.skipped);
  } else if (!fs::is_regular_file(checkpoint)) {
    core::Fail(core::ErrorKind::kUsage, "--checkpoint {}: no such file (expected latest or the path "
               "of a checkpoint, e.g. {}/checkpoints/ckpt_000000050000.pbac)", checkpoint,
               dir.string());
  } else {
    source.path = checkpoint;
  }
  source.checkpoint = true;
  return source;
}

std::unique_ptr<train::Trainer> LoadTrainedRun(const fs::path& dir, RunConfig& run,
                                        const ModelSource& source) {
  run.trainer.buffer_size = run.trainer.batch_size;  // evaluation stores no transitions
  auto task = vecenv::MakeTask(run.env_name, run.task_options);
  auto trainer = std::make_unique<train::Trainer>(task, run.trainer, *run.model);
  if (!source.checkpoint) {
    modelio::ImportAgent(trainer->agent(), source.path);
    return trainer;
  }
  RunConfig saved = LoadRunConfig(dir);
  saved.trainer.buffer_size = saved.trainer.batch_size;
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
      ConfigDifferences(saved_config, WithoutResumableKeys(ReadRunConfig(dir)));
  if (!diff.empty()) {
    core::Fail(core::ErrorKind::kInputData, "checkpoint {} belongs to another configuration than run "
               "{}: {}", source.path.string(), dir.string(), diff.front());
  }
  loader.agent().LoadState(reader, "agent");
  CopyWeights(loader.agent(), trainer->agent());
  return trainer;
}

void EvalActions(agents::Agent& agent, core::ThreadPool& pool, core::MatrixView<const float> obs,
                 int max_batch, core::MatrixView<float> actions) {
  PBAC_CHECK(max_batch >= 1 && actions.rows == obs.rows, "EvalActions: batch {}, {} rows for {}",
             max_batch, actions.rows, obs.rows);
  agent.BeginEvaluation(0);  // as train::Trainer::Evaluate's evaluation 0
  for (int64_t first = 0; first < obs.rows; first += max_batch) {
    const int64_t n = std::min<int64_t>(max_batch, obs.rows - first);
    agent.ActEval(pool, {obs.data + first * obs.cols, n, obs.cols},
                  {actions.data + first * actions.cols, n, actions.cols});
  }
}

}  // namespace pbac::run
