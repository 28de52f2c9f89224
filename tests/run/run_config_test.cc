// `pbac train` configuration: every key bound, defaults < file < flags, and the bad-input rows
// C1-C5 of ecosystem.md §3.2 with their messages (all exit code 2 = core::ErrorKind::kUsage).
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fmt/format.h>
#include <unistd.h>

#include "agents/pbac.h"
#include "agents/registry.h"
#include "run/run_config.h"
#include "run/run_resume.h"
#include "core/error.h"
#include "core/parallel.h"

namespace pbac::run {
namespace {

namespace fs = std::filesystem;

// A run configuration read through LoadRunSettings from `flags` and, when `toml` is not empty,
// a file run.toml (in the test's temporary folder) holding it.
struct Parsed {
  RunConfig run;
  core::Settings settings;
  // A saved resolved configuration, through LoadRunSettingsFromJson.
  struct FromSaved {};
  Parsed(const nlohmann::json& saved, FromSaved) {
    LoadRunSettingsFromJson(settings, run, saved, "saved");
  }
  explicit Parsed(const std::vector<std::string>& flags = {}, const std::string& toml = "") {
    std::string path;
    if (!toml.empty()) {
      const fs::path dir = fs::temp_directory_path() / fmt::format("run_config_test_{}", getpid());
      fs::create_directories(dir);
      path = (dir / "run.toml").string();
      std::ofstream(path) << toml;
    }
    LoadRunSettings(settings, run, path, flags);
  }
  const agents::PbacConfig& pbac() const {
    return dynamic_cast<const agents::AgentConfigOf<agents::PbacConfig, agents::Pbac>&>(*run.model)
        .config;
  }
};

// Expects parsing `flags` (and optionally a TOML file with `toml`) to fail with kUsage and a
// message containing `text`.
void ExpectUsageError(const std::vector<std::string>& flags, const std::string& text,
                      const std::string& toml = "") {
  try {
    Parsed p(flags, toml);
    p.run.Validate();
    ADD_FAILURE() << "accepted; expected an error containing: " << text;
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kUsage) << e.what();
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

TEST(RunConfig, DefaultsAreThePaperSettings) {
  Parsed p;
  p.run.Validate();
  EXPECT_EQ(p.run.env_name, "hopper");
  EXPECT_EQ(p.pbac().num_critics, 10);
  EXPECT_EQ(p.run.trainer.batch_size, 256);
  EXPECT_DOUBLE_EQ(p.pbac().bootstrap_rate, 0.05);
  EXPECT_EQ(p.pbac().posterior_sampling_rate, 5);
  EXPECT_EQ(p.run.trainer.warmup_steps, 10000);
  EXPECT_EQ(p.pbac().critic_network.hidden_dim, 256);
  EXPECT_EQ(p.pbac().critic_network.activation, kernels::Activation::kCrelu);
  const nlohmann::json j = p.settings.ToJson();
  EXPECT_EQ(j["model"]["actor_loss"], "per_head_own_critic");
  EXPECT_EQ(j["training"]["batch_size"], 256);
}

TEST(RunConfig, FileThenFlagsThenAliases) {
  Parsed p({"--training.batch_size", "32", "--env-id", "cartpole-swingup", "--seed", "7",
            "--total-timesteps", "50000", "--num-envs", "4", "--no-model.learn_alpha"},
           "[training]\nbatch_size = 64\ngamma = 0.95\n[model]\nhead_resample = \"every_call\"\n");
  p.run.Validate();
  EXPECT_EQ(p.run.trainer.batch_size, 32);  // flag beats file
  EXPECT_DOUBLE_EQ(p.pbac().gamma, 0.95);  // file beats default
  EXPECT_EQ(p.pbac().head_resample, agents::HeadResample::kEveryCall);
  EXPECT_EQ(p.run.env_name, "cartpole-swingup");
  EXPECT_EQ(p.run.trainer.seed, 7u);
  EXPECT_EQ(p.run.trainer.total_timesteps, 50000);
  EXPECT_EQ(p.run.trainer.num_envs, 4);
  EXPECT_FALSE(p.pbac().learn_alpha);
}

// A saved config.json reads back, strictly and value for value, to the same configuration.
TEST(RunConfig, SavedConfigRoundTrips) {
  Parsed a({"--env-id", "hopper-verysparse", "--env.delay", "1.5", "--model.variance_clamp",
            "1e-7", "--model.actor_activation", "relu", "--no-model.critic_layer_norm",
            "--training.tau", "0.01", "--model.target_entropy", "-2.5", "--logging.result_path",
            "/tmp/some where"});
  const nlohmann::json saved = a.settings.ToJson();
  Parsed b(saved, Parsed::FromSaved());
  EXPECT_EQ(b.settings.ToJson(), saved);
  EXPECT_EQ(b.run.env_name, "hopper-verysparse");
  EXPECT_EQ(b.run.task_options.delay, 1.5);
  EXPECT_FALSE(b.run.task_options.ctrl_cost_weight.has_value());
  EXPECT_EQ(b.pbac().variance_clamp, 1e-7);
  EXPECT_FALSE(b.pbac().critic_network.layer_norm);
  EXPECT_EQ(b.run.result_path, "/tmp/some where");
}

TEST(RunConfig, ASavedConfigWithAnUnknownKeyOrABadValueIsRefusedNamingIt) {
  const nlohmann::json saved = Parsed({"--model.name", "sac"}).settings.ToJson();
  const auto expect_refused = [](const nlohmann::json& config, const std::string& message) {
    try {
      Parsed p(config, Parsed::FromSaved());
      ADD_FAILURE() << "accepted; expected: " << message;
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kUsage) << e.what();
      EXPECT_EQ(std::string(e.what()), message);
    }
  };
  nlohmann::json other_algorithms_key = saved;
  other_algorithms_key["model"]["bootstrap_rate"] = 0.05;
  expect_refused(other_algorithms_key,
                 "unknown key model.bootstrap_rate in saved; model.bootstrap_rate is a key of "
                 "pbac, bootdqnp, ben, not of model.name = sac");
  nlohmann::json out_of_range = saved;
  out_of_range["model"]["num_critics"] = 0;
  expect_refused(out_of_range,
                 "model.num_critics in saved: expected an integer in [1, 1024], got 0");
  nlohmann::json as_text = saved;
  as_text["training"]["batch_size"] = "256";
  expect_refused(as_text,
                 "training.batch_size in saved: expected an integer in [1, 65536], got a string "
                 "\"256\"");
}

TEST(RunConfig, DefaultRunConfigIsTheAlgorithmsResolvedDefaults) {
  for (const char* algo : {"pbac", "redq"}) {
    SCOPED_TRACE(algo);
    const std::optional<nlohmann::json> d = DefaultRunConfig(algo);
    ASSERT_TRUE(d.has_value());
    EXPECT_EQ(*d, Parsed({"--model.name", algo}).settings.ToJson());
  }
  EXPECT_EQ((*DefaultRunConfig("redq"))["training"]["updates_per_step"], 20.0);
  EXPECT_FALSE(DefaultRunConfig("nosuchalgo").has_value());
}

// A run written before pbac had a key (its config.json lacks it) matches a command that has the
// key at the default of the command's algorithm, and only then.
TEST(RunConfig, ResumeAcceptsKeysAddedSinceTheRunAtTheirDefault) {
  const nlohmann::json command = Parsed({"--model.name", "pbac"}).settings.ToJson();
  nlohmann::json old_run = command;
  old_run["training"].erase("stop_when_solved");  // algorithm-independent, default 0
  old_run["model"].erase("num_critics");          // pbac's default 10
  EXPECT_TRUE(ConfigDifferences(old_run, command).empty());

  const nlohmann::json other =
      Parsed({"--model.name", "pbac", "--training.stop_when_solved", "2", "--model.num_critics",
              "5"}).settings.ToJson();
  const std::vector<std::string> diff = ConfigDifferences(old_run, other);
  ASSERT_EQ(diff.size(), 2u);
  EXPECT_EQ(diff[0], "model.num_critics: the run does not have the key, this command has 5");
  EXPECT_EQ(diff[1], "training.stop_when_solved: the run does not have the key, this command has 2");
  // The other way round (the run has a key this pbac does not know) stays a difference.
  nlohmann::json removed = command;
  removed["training"].erase("stop_when_solved");
  EXPECT_EQ(ConfigDifferences(command, removed),
            std::vector<std::string>{
                "training.stop_when_solved: the run has 0, this command does not have the key"});
}

TEST(RunConfig, C1UnknownKeyNamesTheClosest) {
  ExpectUsageError({}, "unknown key training.gama in", "[training]\ngama = 0.99\n");
  ExpectUsageError({}, "run.toml:2:1; did you mean training.gamma?",
                   "[training]\ngama = 0.99\n");
  ExpectUsageError({"--training.gama", "0.9"},
                   "unknown flag --training.gama; did you mean --training.gamma?");
}

TEST(RunConfig, C2WrongType) {
  ExpectUsageError({}, "run.toml:2:14: expected an integer, got a string",
                   "[training]\nbatch_size = \"256\"\n");
  ExpectUsageError({"--system.seed", "1.5"}, "--system.seed: expected an integer");
  ExpectUsageError({}, "training.gamma", "[training]\ngamma = true\n");
}

TEST(RunConfig, C3OutOfRange) {
  ExpectUsageError({"--training.max_steps", "0"}, "--training.max_steps: expected an integer >= 1");
  ExpectUsageError({"--training.batch_size", "0"}, "--training.batch_size");
  ExpectUsageError({"--training.gamma", "1"}, "--training.gamma: expected a number in [0, 1)");
  ExpectUsageError({"--training.tau", "0"}, "--training.tau");
  ExpectUsageError({"--model.actor_lr", "nan"}, "--model.actor_lr");
  ExpectUsageError({"--model.num_critics", "1"}, "--model.num_critics: expected an integer in [2");
  ExpectUsageError({"--model.bootstrap_rate", "1.5"}, "--model.bootstrap_rate");
  ExpectUsageError({"--model.posterior_sampling_rate", "0"}, "--model.posterior_sampling_rate");
  ExpectUsageError({"--env.num_envs", "0"}, "--env.num_envs");
  ExpectUsageError({"--training.eval_episodes", "0"}, "--training.eval_episodes");
  ExpectUsageError({"--training.eval_frequency", "0"}, "--training.eval_frequency");
  // The settings' range is RequireValidThreadCount's: [1, MaxThreadCount()], as --help-keys says.
  ExpectUsageError({"--system.threads", "100000"},
                   fmt::format("--system.threads: expected an integer in [1, {}]",
                               core::ThreadPool::MaxThreadCount()));
  ExpectUsageError({"--training.warmup_steps", "5000", "--training.max_steps", "100"},
                   "training.warmup_steps = 5000: expected an integer in [0, training.max_steps]");
  ExpectUsageError({"--training.buffer_size", "100"},
                   "training.batch_size = 256: expected at most training.buffer_size");
  ExpectUsageError({"--system.seed", "-1"}, "--system.seed: expected an integer >= 0");
}

// training.stop_when_solved: an integer >= 0, default 0 (off); the task check (has_success)
// is the Trainer's (train_test's StopWhenSolved.RefusesNegativeValuesAndTasksWithoutSuccess).
TEST(RunConfig, StopWhenSolvedIsANonNegativeInteger) {
  {
    Parsed p;
    p.run.Validate();
    EXPECT_EQ(p.run.trainer.stop_when_solved, 0);
    EXPECT_EQ(p.settings.ToJson()["training"]["stop_when_solved"], 0);
  }
  {
    Parsed p({"--training.stop_when_solved=2", "--env.name=metaworld-reach"});
    p.run.Validate();
    EXPECT_EQ(p.run.trainer.stop_when_solved, 2);
  }
  ExpectUsageError({"--training.stop_when_solved", "-1"},
                   "--training.stop_when_solved: expected an integer >= 0");
  ExpectUsageError({"--training.stop_when_solved", "1.5"},
                   "--training.stop_when_solved: expected an integer");
  ExpectUsageError({"--training.stop_when_solved", "yes"},
                   "--training.stop_when_solved: expected an integer");
  ExpectUsageError({}, "run.toml:2:20: expected an integer, got a string",
                   "[training]\nstop_when_solved = \"2\"\n");
}

TEST(RunConfig, C4MalformedOrDuplicateToml) {
  ExpectUsageError({}, "run.toml:3", "[system]\nseed = 1\nseed = 2\n");
  ExpectUsageError({}, "run.toml:1:10: error while parsing table header",
                   "[training\nbatch_size = 1\n");
}

// model.name picks the algorithm's keys and defaults, from a flag or the file.
TEST(RunConfig, ModelNameSelectsTheAlgorithmsKeysAndDefaults) {
  Parsed sac({"--model.name", "sac", "--model.num_critics", "3"});
  sac.run.Validate();
  EXPECT_EQ(sac.run.model->algorithm(), "sac");
  const nlohmann::json j = sac.settings.ToJson();
  EXPECT_EQ(j["model"]["num_critics"], 3);
  EXPECT_EQ(j["model"]["critic_activation"], "relu");  // ObjectRL's SAC networks
  EXPECT_EQ(j["model"]["critic_layer_norm"], false);
  EXPECT_FALSE(j["model"].contains("bootstrap_rate"));
  EXPECT_EQ(sac.run.trainer.updates_per_step, 1.0);

  // REDQ asks for 20 updates per env step; a flag still wins, and so does a file.
  Parsed redq({"--model.name=redq"});
  EXPECT_EQ(redq.run.trainer.updates_per_step, 20.0);
  EXPECT_EQ(redq.settings.ToJson()["model"]["target_subset"], 2);
  Parsed redq_objectrl({"--model.name", "redq", "--training.updates_per_step", "1"});
  EXPECT_EQ(redq_objectrl.run.trainer.updates_per_step, 1.0);
  Parsed from_file({}, "[model]\nname = \"redq\"\n[training]\nupdates_per_step = 5\n");
  EXPECT_EQ(from_file.run.model->algorithm(), "redq");
  EXPECT_EQ(from_file.run.trainer.updates_per_step, 5.0);
  // The flag beats the file for model.name too.
  Parsed flag_wins({"--model.name", "td3"}, "[model]\nname = \"redq\"\n");
  EXPECT_EQ(flag_wins.run.model->algorithm(), "td3");

  // Every registered algorithm parses at its defaults and round-trips through its config.json.
  for (const std::string& name : agents::AlgorithmNames()) {
    SCOPED_TRACE(name);
    Parsed a({"--model.name", name});
    a.run.Validate();
    EXPECT_EQ(a.run.model->algorithm(), name);
    const nlohmann::json saved = a.settings.ToJson();
    Parsed b(saved, Parsed::FromSaved());
    EXPECT_EQ(b.settings.ToJson(), saved);
  }
}

// A model key of another algorithm names the algorithms that have it.
TEST(RunConfig, KeyOfAnotherAlgorithmSaysWhose) {
  ExpectUsageError({"--model.name", "sac", "--model.bootstrap_rate", "0.1"},
                   "unknown flag --model.bootstrap_rate; model.bootstrap_rate is a key of pbac, "
                   "bootdqnp, ben, not of model.name = sac");
  ExpectUsageError({"--model.name", "td3"},
                   "model.temperature is a key of sunrise, not of model.name = td3",
                   "[model]\ntemperature = 3.0\n");
  ExpectUsageError({"--model.name", "pbac", "--model.policy_delay", "2"},
                   "model.policy_delay is a key of sac, redq, td3, drnd, not of model.name = pbac");
}

TEST(RunConfig, C5UnknownEnvOrAlgorithm) {
  ExpectUsageError({"--env.name", "hoper"}, "got \"hoper\"; did you mean hopper?");
  ExpectUsageError({"--model.name", "pbca"}, "got \"pbca\"; did you mean pbac?");
  ExpectUsageError({}, "got \"sacc\"; did you mean sac?", "[model]\nname = \"sacc\"\n");
}

}  // namespace
}  // namespace pbac::run
