#include "run/run_config.h"

#include <algorithm>
#include <functional>
#include <optional>

#include "agents/registry.h"
#include "core/config.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/strings.h"

namespace pbac::run {
namespace {

// "model.x is a key of pbac, redq, not of model.name = sac" for a model key other algorithms
// have; "" otherwise.
std::string OtherAlgorithmsNote(std::string_view key, const std::string& algorithm) {
  if (!key.starts_with("model.")) return "";
  std::vector<std::string> owners;
  for (const agents::AlgorithmInfo& a : agents::Algorithms()) {
    const std::unique_ptr<agents::AgentConfig> config = a.make_config(a.name);
    core::Settings keys;
    config->Register(keys);
    const std::vector<std::string> names = keys.Keys();
    if (std::find(names.begin(), names.end(), key) != names.end()) owners.emplace_back(a.name);
  }
  if (owners.empty()) return "";
  return fmt::format("{} is a key of {}, not of model.name = {}", key, core::JoinComma(owners),
                     algorithm);
}

// model.name first, from the sources `apply_sources` applies, because it decides which model.*
// keys exist; then every key from them, strictly.
void LoadRunSettingsFrom(core::Settings& settings, RunConfig& run,
                         const std::function<void(core::Settings&)>& apply_sources) {
  {
    core::Settings first;  // model.name only
    AddModelNameKey(first, run.model_name);
    first.IgnoreUnknownKeys();
    apply_sources(first);
  }
  RegisterRunSettings(settings, run);
  apply_sources(settings);
}

}  // namespace

void AddModelNameKey(core::Settings& s, std::string& model_name) {
  s.AddString("model.name", &model_name, "algorithm (see `pbac algorithms`)")
      .OneOf(agents::AlgorithmNames());
}

void LoadRunSettings(core::Settings& settings, RunConfig& run, const std::string& toml_path,
                     std::span<const std::string> flags) {
  std::optional<core::TomlSource> file;  // read and parsed once for both passes
  if (!toml_path.empty()) file = core::TomlSource::ReadFile(toml_path);
  LoadRunSettingsFrom(settings, run, [&](core::Settings& s) {
    if (file) s.LoadToml(*file);
    s.ApplyFlags(flags);
  });
}

void LoadRunSettingsFromJson(core::Settings& settings, RunConfig& run,
                             const nlohmann::json& config, std::string_view source_name) {
  LoadRunSettingsFrom(settings, run, [&](core::Settings& s) { s.LoadJson(config, source_name); });
}

void RunConfig::Validate() {
  trainer.seed = static_cast<uint64_t>(seed);
  if (!model_file.empty()) task_options.model_file = model_file;
  trainer.Validate();
  PBAC_CHECK(model != nullptr && model->algorithm() == model_name,
             "RunConfig::Validate before RegisterRunSettings, or model.name changed after it");
  model->Validate();
  core::ThreadPool::RequireValidThreadCount("system.threads", threads);
}

void RegisterRunSettings(core::Settings& s, RunConfig& run) {
  run.model = agents::MakeAgentConfig(run.model_name);
  train::TrainerConfig& t = run.trainer;
  t.updates_per_step = run.model->training_defaults().updates_per_step;
  // env
  s.AddString("env.name", &run.env_name, "task id (see `pbac envs`)").OneOf(vecenv::TaskIds());
  s.AddOptionalDouble("env.delay", &run.task_options.delay,
                      "position-delay threshold c in metres (locomotion tasks)");
  s.AddOptionalDouble("env.ctrl_cost_weight", &run.task_options.ctrl_cost_weight,
                      "control-cost weight w (locomotion tasks)")
      .Min(0);
  s.AddBool("env.goal_observable", &run.task_options.goal_observable,
            "show the goal in the observation (Meta-World tasks; hidden by default)");
  s.AddBool("env.dense_reward", &run.task_options.dense_reward,
            "Meta-World's shaped v2 reward instead of success - 1 (Meta-World tasks)");
  s.AddString("env.model_file", &run.model_file,
              "MJCF file loaded in place of the task's built-in model (empty: built-in)");
  // training (and env.num_envs)
  train::RegisterSettings(s, t);
  // system
  s.AddInt("system.seed", &run.seed, "master seed").Min(0);
  // The range is core::ThreadPool::RequireValidThreadCount's (Validate), from the same bound.
  s.AddInt("system.threads", &run.threads,
           fmt::format("worker threads (including the main one; at most {} x the {} hardware "
                       "threads)",
                       core::ThreadPool::kThreadsPerHardwareThread,
                       core::ThreadPool::HardwareConcurrency()))
      .Range(1, core::ThreadPool::MaxThreadCount());
  // logging
  s.AddString("logging.result_path", &run.result_path, "root folder of the run folders");
  s.AddString("logging.label", &run.label,
              "the run's name in pbac report's tables (empty: the algorithm, with the keys that "
              "tell its configurations apart; sweep variants set ALGO:VARIANT)");
  s.AddInt("logging.log_every_updates", &run.log_every_updates,
           "updates between loss records in metrics.jsonl (0: none)")
      .Min(0);
  s.AddBool("logging.progress", &run.progress, "progress display on stderr");
  s.AddDouble("logging.progress_every_s", &run.progress_every_s,
              "seconds between progress lines when stderr is not a terminal (a line is also "
              "printed at each evaluation)")
      .Above(0);
  s.AddInt("logging.video_every", &run.video_every,
           "env steps between videos of an evaluation episode in the run's videos/ folder (0: "
           "none; tasks with a MuJoCo model; see pbac render)")
      .Min(0);
  s.AddInt("logging.checkpoint_every", &run.checkpoint_every,
           "env steps between checkpoints in the run's checkpoints/ folder (0: only when stopped "
           "by a signal and at the end)")
      .Min(0);
  s.AddInt("logging.keep_checkpoints", &run.keep_checkpoints, "newest checkpoints kept")
      .Range(1, 1000);
  // model
  AddModelNameKey(s, run.model_name);
  run.model->Register(s);
  s.SetUnknownKeyNote([name = run.model_name](std::string_view key) {
    return OtherAlgorithmsNote(key, name);
  });
  // CleanRL aliases
  s.AddAlias("env-id", "env.name");
  s.AddAlias("seed", "system.seed");
  s.AddAlias("total-timesteps", "training.max_steps");
  s.AddAlias("num-envs", "env.num_envs");
}

std::optional<nlohmann::json> DefaultRunConfig(const std::string& model_name) {
  const std::vector<std::string> names = agents::AlgorithmNames();
  if (std::find(names.begin(), names.end(), model_name) == names.end()) return std::nullopt;
  core::Settings settings;
  RunConfig run;
  run.model_name = model_name;
  RegisterRunSettings(settings, run);
  return settings.ToJson();
}

}  // namespace pbac::run
