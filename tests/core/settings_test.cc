// core/settings.h: strict TOML and flag binding (ecosystem.md §3.2 rows C1-C5, C8).
#include "core/settings.h"

#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace pbac::core {
namespace {

enum class Algo { kSac = 0, kRedq = 1, kPbac = 7 };

struct Config {
  std::string env_name = "hopper";
  int batch_size = 256;
  double gamma = 0.99;
  double tau = 0.005;
  std::int64_t total_timesteps = 1'000'000;
  int eval_episodes = 10;
  bool autotune = true;
  std::optional<double> target_entropy;
  std::optional<double> max_grad_norm = 10.0;
  std::int64_t seed = 1;
  int num_envs = 1;
  Algo algo = Algo::kPbac;
  std::string result_path = "./runs";
  bool progress = false;
  bool verbose = false;  // top-level key
};

void Register(Settings& s, Config& c) {
  s.AddBool("verbose", &c.verbose, "more log output");
  s.AddString("env.name", &c.env_name, "task id").OneOf({"hopper", "walker", "cheetah"});
  s.AddInt("training.batch_size", &c.batch_size, "minibatch size").Range(1, 4096);
  s.AddDouble("training.gamma", &c.gamma, "discount").Min(0).Below(1);
  s.AddDouble("training.tau", &c.tau, "Polyak factor").Above(0).Max(1);
  s.AddInt("training.total_timesteps", &c.total_timesteps, "env steps").Min(1);
  s.AddInt("training.eval_episodes", &c.eval_episodes, "episodes per evaluation").Min(1);
  s.AddBool("training.autotune", &c.autotune, "tune the entropy coefficient");
  s.AddOptionalDouble("training.target_entropy", &c.target_entropy, "entropy target");
  s.AddOptionalDouble("training.max_grad_norm", &c.max_grad_norm, "gradient clip").Above(0);
  s.AddInt("system.seed", &c.seed, "master seed").Min(0);
  s.AddInt("system.num_envs", &c.num_envs, "parallel envs").Range(1, 1024);
  s.AddEnum("model.name", &c.algo,
            {{"sac", Algo::kSac}, {"redq", Algo::kRedq}, {"pbac", Algo::kPbac}}, "algorithm");
  s.AddString("logging.result_path", &c.result_path, "run folder root");
  s.AddBool("logging.progress", &c.progress, "progress bar");
  s.AddAlias("env-id", "env.name");
  s.AddAlias("seed", "system.seed");
  s.AddAlias("total-timesteps", "training.total_timesteps");
  s.AddAlias("num-envs", "system.num_envs");
}

class SettingsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "pbac_settings_XXXXXX").string();
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
    Register(settings_, config_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Writes `text` to <tmp>/<name> and returns the path.
  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  void Load(const std::string& text) { settings_.LoadTomlFile(Write("run.toml", text)); }
  std::string Path() const { return (dir_ / "run.toml").string(); }
  void Flags(std::vector<std::string> args) { settings_.ApplyFlags(args); }

  std::filesystem::path dir_;
  Config config_;
  Settings settings_;
};

// Runs `fn` and checks that it throws core::Error(kUsage) with exactly `message`.
void ExpectUsage(const std::function<void()>& fn, const std::string& message) {
  try {
    fn();
    ADD_FAILURE() << "no error; expected: " << message;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage) << e.what();
    EXPECT_EQ(e.exit_code(), 2);
    EXPECT_EQ(std::string(e.what()), message);
  }
}

// Same, but checks only that the message starts with `prefix` and contains `part`.
void ExpectUsagePrefix(const std::function<void()>& fn, const std::string& prefix,
                       const std::string& part = "") {
  try {
    fn();
    ADD_FAILURE() << "no error; expected: " << prefix;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage) << e.what();
    const std::string what = e.what();
    EXPECT_EQ(what.substr(0, prefix.size()), prefix) << what;
    EXPECT_NE(what.find(part), std::string::npos) << what;
  }
}

void ExpectInternal(const std::function<void()>& fn) {
  try {
    fn();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInternal) << e.what();
  }
}

// ---- defaults, precedence, sources --------------------------------------------------------------

TEST_F(SettingsTest, DefaultsInJson) {
  const nlohmann::json expected = {
      {"verbose", false},
      {"env", {{"name", "hopper"}}},
      {"training",
       {{"batch_size", 256},
        {"gamma", 0.99},
        {"tau", 0.005},
        {"total_timesteps", 1000000},
        {"eval_episodes", 10},
        {"autotune", true},
        {"target_entropy", nullptr},
        {"max_grad_norm", 10.0}}},
      {"system", {{"seed", 1}, {"num_envs", 1}}},
      {"model", {{"name", "pbac"}}},
      {"logging", {{"result_path", "./runs"}, {"progress", false}}},
  };
  EXPECT_EQ(settings_.ToJson(), expected);
  EXPECT_EQ(settings_.SourcesJson(), nlohmann::json::object());
  EXPECT_EQ(settings_.Origin("training.gamma").source, SettingSource::kDefault);
  EXPECT_EQ(settings_.Keys().size(), 15u);
  EXPECT_EQ(settings_.Keys().front(), "verbose");
  EXPECT_EQ(settings_.Keys().back(), "logging.progress");
}

TEST_F(SettingsTest, FileThenFlagsPrecedence) {
  Load("verbose = true\n"
       "[training]\n"
       "batch_size = 128\n"
       "gamma = 0.95\n"
       "[system]\n"
       "seed = 5\n");
  EXPECT_EQ(config_.batch_size, 128);
  EXPECT_EQ(config_.gamma, 0.95);
  EXPECT_EQ(config_.seed, 5);
  EXPECT_TRUE(config_.verbose);
  Flags({"--training.batch_size", "64", "--seed=9"});
  EXPECT_EQ(config_.batch_size, 64);  // flag over file
  EXPECT_EQ(config_.gamma, 0.95);     // file over default
  EXPECT_EQ(config_.seed, 9);
  EXPECT_EQ(config_.tau, 0.005);  // default
  EXPECT_EQ(settings_.Origin("training.gamma").source, SettingSource::kFile);
  EXPECT_EQ(settings_.Origin("training.gamma").where, Path() + ":4:1");
  EXPECT_EQ(settings_.Origin("system.seed").source, SettingSource::kFlag);
  EXPECT_EQ(settings_.Origin("system.seed").where, "--seed");
  const nlohmann::json sources = {
      {"verbose", {{"source", "file"}, {"where", Path() + ":1:1"}}},
      {"training.batch_size", {{"source", "flag"}, {"where", "--training.batch_size"}}},
      {"training.gamma", {{"source", "file"}, {"where", Path() + ":4:1"}}},
      {"system.seed", {{"source", "flag"}, {"where", "--seed"}}},
  };
  EXPECT_EQ(settings_.SourcesJson(), sources);
  EXPECT_EQ(settings_.ToJson()["training"]["batch_size"], 64);
  EXPECT_EQ(settings_.ToJson()["system"]["seed"], 9);
}

TEST_F(SettingsTest, FlagsWinEvenWhenTheFileComesLater) {
  Flags({"--training.batch_size", "64"});
  Load("[training]\nbatch_size = 128\ngamma = 0.5\n");
  EXPECT_EQ(config_.batch_size, 64);
  EXPECT_EQ(config_.gamma, 0.5);
  EXPECT_EQ(settings_.Origin("training.batch_size").source, SettingSource::kFlag);
  // A bad value in the file is still an error, even for a key a flag overrides.
  ExpectUsage(
      [&] { Load("[training]\nbatch_size = 0\n"); },
      "training.batch_size in " + Path() + ":2:14: expected an integer in [1, 4096], got 0");
}

TEST_F(SettingsTest, AnErrorChangesNothing) {
  // The bad key comes after good ones: nothing is written, nothing is marked as set.
  ExpectUsagePrefix([&] { Load("[training]\ngamma = 0.5\nbatch_size = 0\n"); },
                    "training.batch_size in ");
  ExpectUsagePrefix([&] { Flags({"--seed", "4", "--env-id", "walker", "--num-envs", "0"}); },
                    "--num-envs: ");
  EXPECT_EQ(config_.gamma, 0.99);
  EXPECT_EQ(config_.seed, 1);
  EXPECT_EQ(config_.env_name, "hopper");
  EXPECT_EQ(settings_.SourcesJson(), nlohmann::json::object());
}

TEST_F(SettingsTest, LaterFileWins) {
  settings_.LoadTomlFile(Write("preset.toml", "[training]\ngamma = 0.9\ntau = 0.01\n"));
  settings_.LoadTomlFile(Write("user.toml", "[training]\ngamma = 0.8\n"));
  EXPECT_EQ(config_.gamma, 0.8);
  EXPECT_EQ(config_.tau, 0.01);
  EXPECT_EQ(settings_.Origin("training.tau").where, (dir_ / "preset.toml").string() + ":3:1");
  EXPECT_EQ(settings_.Origin("training.gamma").where, (dir_ / "user.toml").string() + ":2:1");
}

TEST_F(SettingsTest, DottedKeysAndIntegersForNumbers) {
  Load("training.gamma = 0\ntraining.tau = 1\nsystem.seed = 0\n");
  EXPECT_EQ(config_.gamma, 0.0);
  EXPECT_EQ(config_.tau, 1.0);
  EXPECT_EQ(config_.seed, 0);
}

TEST_F(SettingsTest, LoadTomlStringNamesTheSource) {
  settings_.LoadTomlString("[training]\ngamma = 0.5\n", "presets/hopper.toml");
  EXPECT_EQ(config_.gamma, 0.5);
  EXPECT_EQ(settings_.Origin("training.gamma").where, "presets/hopper.toml:2:1");
  ExpectUsage([&] { settings_.LoadTomlString("[training]\n\ngama = 0.99\n", "run.toml"); },
              "unknown key training.gama in run.toml:3:1; did you mean training.gamma?");
}

// ---- C1: unknown keys ---------------------------------------------------------------------------

TEST_F(SettingsTest, UnknownKeyInSectionSuggests) {
  ExpectUsage([&] { Load("[training]\nbatch_size = 256\ngama = 0.99\n"); },
              "unknown key training.gama in " + Path() + ":3:1; did you mean training.gamma?");
}

TEST_F(SettingsTest, UnknownKeyWithoutSuggestion) {
  ExpectUsage([&] { Load("[training]\nzzqqxxyy = 1\n"); },
              "unknown key training.zzqqxxyy in " + Path() + ":2:1");
  ExpectUsage([&] { Load("qwertyuiop = 1\n"); }, "unknown key qwertyuiop in " + Path() + ":1:1");
}

TEST_F(SettingsTest, UnknownTopLevelKeyNamesItsSection) {
  ExpectUsage([&] { Load("gamma = 0.9\n"); },
              "unknown key gamma in " + Path() + ":1:1; did you mean training.gamma?");
  ExpectUsage([&] { Load("[env]\nseed = 3\n"); },
              "unknown key env.seed in " + Path() + ":2:1; did you mean system.seed?");
  // A CleanRL name used as a TOML key points at the canonical key.
  ExpectUsage([&] { Load("total_timesteps = 5\n"); },
              "unknown key total_timesteps in " + Path() +
                  ":1:1; did you mean training.total_timesteps?");
}

TEST_F(SettingsTest, UnknownSection) {
  ExpectUsage([&] { Load("[trainig]\ngamma = 0.9\n"); },
              "unknown key trainig.gamma in " + Path() + ":2:1; did you mean training.gamma?");
  ExpectUsage([&] { Load("[sytem]\n"); },
              "unknown key sytem in " + Path() + ":1:2; did you mean system?");
}

TEST_F(SettingsTest, DeeperNestingIsUnknown) {
  ExpectUsage([&] { Load("[training.qqqqqqqqqq]\nx = 1\n"); },
              "unknown key training.qqqqqqqqqq in " + Path() + ":1:11");
  ExpectUsage([&] { Load("training.gamma.x = 1\n"); },
              "unknown key training.gamma.x in " + Path() + ":1:16; did you mean training.gamma?");
  ExpectUsage([&] { Load("[training.gamma]\nx = 1\n"); },
              "unknown key training.gamma.x in " + Path() + ":2:1; did you mean training.gamma?");
  ExpectUsage([&] { Load("verbose.x = 1\n"); },
              "unknown key verbose.x in " + Path() + ":1:9; did you mean verbose?");
}

TEST_F(SettingsTest, DottedUnknownKey) {
  ExpectUsage([&] { Load("training.gama = 0.99\n"); },
              "unknown key training.gama in " + Path() + ":1:10; did you mean training.gamma?");
}

TEST_F(SettingsTest, FirstProblemInFileOrderIsReported) {
  // toml++ iterates tables in key order; the error must still be the first one in the file.
  ExpectUsage([&] { Load("[training]\ntau = 0\nbatch_size = 0\n"); },
              "training.tau in " + Path() + ":2:7: expected a number in (0, 1], got 0");
  ExpectUsage([&] { Load("[training]\nxxxxxxxxxx = 1\naaaaaaaaaa = 2\n"); },
              "unknown key training.xxxxxxxxxx in " + Path() + ":2:1");
}

TEST_F(SettingsTest, SectionMustBeATable) {
  ExpectUsage(
      [&] { Load("training = 5\n"); },
      "training in " + Path() + ":1:12: expected a section (table [training]), got an integer 5");
  ExpectUsage([&] { Load("[[system]]\nseed = 1\n"); },
              "system in " + Path() + ":1:1: expected a section (table [system]), got an array");
}

// ---- C2: wrong types ----------------------------------------------------------------------------

TEST_F(SettingsTest, WrongTypes) {
  ExpectUsage(
      [&] { Load("[training]\nbatch_size = \"256\"\n"); },
      "training.batch_size in " + Path() + ":2:14: expected an integer, got a string \"256\"");
  ExpectUsage([&] { Load("[system]\nseed = 1.5\n"); },
              "system.seed in " + Path() + ":2:8: expected an integer, got a float 1.5");
  ExpectUsage([&] { Load("[training]\ntotal_timesteps = 1e6\n"); },
              "training.total_timesteps in " + Path() +
                  ":2:19: expected an integer, got a float 1000000.0");
  ExpectUsage([&] { Load("[training]\ngamma = true\n"); },
              "training.gamma in " + Path() + ":2:9: expected a number, got a boolean true");
  ExpectUsage([&] { Load("[training]\nautotune = 1\n"); },
              "training.autotune in " + Path() + ":2:12: expected a boolean, got an integer 1");
  ExpectUsage(
      [&] { Load("[training]\nautotune = \"true\"\n"); },
      "training.autotune in " + Path() + ":2:12: expected a boolean, got a string \"true\"");
  ExpectUsage(
      [&] { Load("[env]\nname = 5\n"); },
      "env.name in " + Path() + ":2:8: expected one of hopper, walker, cheetah, got an integer 5");
  ExpectUsage([&] { Load("[logging]\nresult_path = [1, 2]\n"); },
              "logging.result_path in " + Path() + ":2:15: expected a string, got an array");
  ExpectUsage([&] { Load("[system]\nseed = { a = 1 }\n"); },
              "system.seed in " + Path() + ":2:8: expected an integer, got a table");
  ExpectUsage([&] { Load("[system]\nseed = 1979-05-27\n"); },
              "system.seed in " + Path() + ":2:8: expected an integer, got a date");
  ExpectUsage([&] { Load("[training]\ntarget_entropy = \"auto\"\n"); },
              "training.target_entropy in " + Path() +
                  ":2:18: expected a number or \"none\", got a string \"auto\"");
}

// ---- C3: ranges ---------------------------------------------------------------------------------

TEST_F(SettingsTest, OutOfRangeInFile) {
  ExpectUsage(
      [&] { Load("[training]\nbatch_size = 0\n"); },
      "training.batch_size in " + Path() + ":2:14: expected an integer in [1, 4096], got 0");
  ExpectUsage(
      [&] { Load("[training]\nbatch_size = 4097\n"); },
      "training.batch_size in " + Path() + ":2:14: expected an integer in [1, 4096], got 4097");
  ExpectUsage([&] { Load("[training]\ntau = 0.0\n"); },
              "training.tau in " + Path() + ":2:7: expected a number in (0, 1], got 0");
  ExpectUsage([&] { Load("[training]\ngamma = 1.0\n"); },
              "training.gamma in " + Path() + ":2:9: expected a number in [0, 1), got 1");
  ExpectUsage([&] { Load("[training]\ngamma = -0.5\n"); },
              "training.gamma in " + Path() + ":2:9: expected a number in [0, 1), got -0.5");
  ExpectUsage([&] { Load("[training]\ngamma = nan\n"); },
              "training.gamma in " + Path() + ":2:9: expected a number in [0, 1), got nan");
  ExpectUsage([&] { Load("[training]\ntotal_timesteps = 0\n"); },
              "training.total_timesteps in " + Path() + ":2:19: expected an integer >= 1, got 0");
  ExpectUsage([&] { Load("[training]\ntarget_entropy = inf\n"); },
              "training.target_entropy in " + Path() + ":2:18: expected a finite number, got inf");
  ExpectUsage([&] { Load("[training]\nmax_grad_norm = 0\n"); },
              "training.max_grad_norm in " + Path() +
                  ":2:17: expected a number > 0 or \"none\", got 0");
  // An int field: values past int's range are out of range, with the type's limit shown.
  ExpectUsage([&] { Load("[training]\neval_episodes = 3000000000\n"); },
              "training.eval_episodes in " + Path() +
                  ":2:17: expected an integer in [1, 2147483647], got 3000000000");
  ExpectUsage(
      [&] { Load("[system]\nnum_envs = 3000000000\n"); },
      "system.num_envs in " + Path() + ":2:12: expected an integer in [1, 1024], got 3000000000");
  // Nothing was written by the failed loads.
  EXPECT_EQ(config_.batch_size, 256);
  EXPECT_EQ(config_.gamma, 0.99);
  EXPECT_EQ(config_.eval_episodes, 10);
}

TEST_F(SettingsTest, BoundsAreInclusiveOrExclusiveAsDeclared) {
  Load("[training]\nbatch_size = 4096\ngamma = 0\ntau = 1\n[system]\nnum_envs = 1024\n");
  EXPECT_EQ(config_.batch_size, 4096);
  EXPECT_EQ(config_.gamma, 0.0);
  EXPECT_EQ(config_.tau, 1.0);
  EXPECT_EQ(config_.num_envs, 1024);
}

// ---- C4: malformed files ------------------------------------------------------------------------

TEST_F(SettingsTest, MalformedToml) {
  ExpectUsagePrefix([&] { Load("[training]\ngamma = \n"); },
                    "invalid TOML in " + Path() + ":2:9: error while parsing", "expected value");
  ExpectUsagePrefix([&] { Load("[training\n"); }, "invalid TOML in " + Path() + ":1:");
  ExpectUsagePrefix([&] { Load("x = \"\xff\"\n"); }, "invalid TOML in " + Path() + ":1:", "utf-8");
  ExpectUsagePrefix([&] { Load("x = 99999999999999999999\n"); },
                    "invalid TOML in " + Path() + ":1:", "64 bits");
}

TEST_F(SettingsTest, DuplicateKey) {
  ExpectUsagePrefix([&] { Load("[system]\nseed = 1\nseed = 2\n"); },
                    "invalid TOML in " + Path() + ":3:", "cannot redefine existing integer 'seed'");
  ExpectUsagePrefix(
      [&] { Load("[system]\nseed = 1\n[system]\nnum_envs = 2\n"); },
      "invalid TOML in " + Path() + ":3:1: ", "cannot redefine existing table 'system'");
}

TEST_F(SettingsTest, UnreadableFile) {
  const std::string missing = (dir_ / "missing.toml").string();
  ExpectUsage([&] { settings_.LoadTomlFile(missing); },
              "cannot read config file " + missing + ": No such file or directory");
  ExpectUsage([&] { settings_.LoadTomlFile(dir_.string()); },
              "cannot read config file " + dir_.string() + ": Is a directory");
}

TEST_F(SettingsTest, EmptyFileChangesNothing) {
  Load("");
  Load("# only a comment\n[training]\n");
  EXPECT_EQ(settings_.SourcesJson(), nlohmann::json::object());
}

// ---- flags --------------------------------------------------------------------------------------

TEST_F(SettingsTest, FlagForms) {
  Flags({"--training.batch_size", "64", "--training.gamma=0.9", "--training.tau", "1e-2",
         "--logging.result_path=/tmp/x=y", "--training.eval-episodes", "3", "--verbose"});
  EXPECT_EQ(config_.batch_size, 64);
  EXPECT_EQ(config_.gamma, 0.9);
  EXPECT_EQ(config_.tau, 0.01);
  EXPECT_EQ(config_.result_path, "/tmp/x=y");  // split at the first '='
  EXPECT_EQ(config_.eval_episodes, 3);         // kebab-case works for every key
  EXPECT_TRUE(config_.verbose);
  EXPECT_EQ(settings_.Origin("training.eval_episodes").where, "--training.eval-episodes");
}

TEST_F(SettingsTest, CleanRlAliases) {
  Flags({"--env-id", "walker", "--seed", "7", "--total-timesteps", "500", "--num-envs=4"});
  EXPECT_EQ(config_.env_name, "walker");
  EXPECT_EQ(config_.seed, 7);
  EXPECT_EQ(config_.total_timesteps, 500);
  EXPECT_EQ(config_.num_envs, 4);
  EXPECT_EQ(settings_.Origin("env.name").where, "--env-id");
  Settings other;
  Config c;
  Register(other, c);
  std::vector<std::string> args = {"--env_id", "cheetah", "--total_timesteps", "1_000"};
  other.ApplyFlags(args);  // snake_case spelling of an alias
  EXPECT_EQ(c.env_name, "cheetah");
  EXPECT_EQ(c.total_timesteps, 1000);
}

TEST_F(SettingsTest, BoolForms) {
  Flags({"--logging.progress"});
  EXPECT_TRUE(config_.progress);
  auto run = [](std::vector<std::string> args) {
    Settings s;
    Config c;
    Register(s, c);
    s.ApplyFlags(args);
    return c.autotune;
  };
  EXPECT_TRUE(run({"--training.autotune"}));
  EXPECT_FALSE(run({"--no-training.autotune"}));
  EXPECT_FALSE(run({"--training.no-autotune"}));
  EXPECT_FALSE(run({"--training.no_autotune"}));
  EXPECT_FALSE(run({"--training.autotune=false"}));
  EXPECT_TRUE(run({"--training.autotune=true"}));
  EXPECT_FALSE(run({"--training.autotune=False"}));
  EXPECT_TRUE(run({}));
  ExpectUsage([&] { run({"--training.autotune=yes"}); },
              "--training.autotune: expected true or false, got \"yes\"");
  ExpectUsage([&] { run({"--no-training.autotune=true"}); },
              "flag --no-training.autotune takes no value, got \"true\"");
  ExpectUsage([&] { run({"--training.autotune", "false"}); },
              "unexpected argument \"false\" after --training.autotune; write "
              "--training.autotune=false");
  ExpectUsage([&] { run({"--no-training.gamma"}); },
              "unknown flag --no-training.gamma; training.gamma is not a boolean (expected a "
              "number in [0, 1))");
}

TEST_F(SettingsTest, StrictIntegers) {
  auto run = [](std::vector<std::string> args) {
    Settings s;
    Config c;
    Register(s, c);
    s.ApplyFlags(args);
    return c.seed;
  };
  EXPECT_EQ(run({"--system.seed", "42"}), 42);
  EXPECT_EQ(run({"--system.seed", "+42"}), 42);
  EXPECT_EQ(run({"--system.seed", "1_000"}), 1000);
  EXPECT_EQ(run({"--system.seed", "9223372036854775807"}), INT64_MAX);
  ExpectUsage([&] { run({"--system.seed", "abc"}); },
              "--system.seed: expected an integer >= 0, got \"abc\"");
  ExpectUsage([&] { run({"--system.seed", "1.5"}); },
              "--system.seed: expected an integer >= 0, got \"1.5\"");
  ExpectUsage([&] { run({"--system.seed", "1e3"}); },
              "--system.seed: expected an integer >= 0, got \"1e3\"");
  ExpectUsage([&] { run({"--system.seed", "2^70"}); },
              "--system.seed: expected an integer >= 0, got \"2^70\"");
  ExpectUsage([&] { run({"--system.seed", "0x10"}); },
              "--system.seed: expected an integer >= 0, got \"0x10\"");
  ExpectUsage([&] { run({"--system.seed", " 5"}); },
              "--system.seed: expected an integer >= 0, got \" 5\"");
  ExpectUsage([&] { run({"--system.seed", "5 "}); },
              "--system.seed: expected an integer >= 0, got \"5 \"");
  ExpectUsage([&] { run({"--system.seed="}); },
              "--system.seed: expected an integer >= 0, got \"\"");
  ExpectUsage([&] { run({"--system.seed", "-"}); },
              "--system.seed: expected an integer >= 0, got \"-\"");
  ExpectUsage([&] { run({"--system.seed", "1__0"}); },
              "--system.seed: expected an integer >= 0, got \"1__0\"");
  ExpectUsage([&] { run({"--system.seed", "_1"}); },
              "--system.seed: expected an integer >= 0, got \"_1\"");
  ExpectUsage([&] { run({"--seed", "-1"}); }, "--seed: expected an integer >= 0, got -1");
  ExpectUsage([&] { run({"--system.seed", "1180591620717411303424"}); },
              "--system.seed: expected an integer in [0, 9223372036854775807], got "
              "1180591620717411303424");
  ExpectUsage([&] { run({"--system.seed", "9223372036854775808"}); },
              "--system.seed: expected an integer in [0, 9223372036854775807], got "
              "9223372036854775808");
}

TEST_F(SettingsTest, IntFieldRangeFromFlags) {
  ExpectUsage(
      [&] {
        Flags({"--num-envs", "0"});
      },
      "--num-envs: expected an integer in [1, 1024], got 0");
  ExpectUsage([&] { Flags({"--training.eval_episodes", "2147483648"}); },
              "--training.eval_episodes: expected an integer in [1, 2147483647], got 2147483648");
  EXPECT_EQ(config_.num_envs, 1);
  EXPECT_EQ(config_.eval_episodes, 10);
}

TEST_F(SettingsTest, StrictNumbers) {
  auto run = [](std::vector<std::string> args) {
    Settings s;
    Config c;
    Register(s, c);
    s.ApplyFlags(args);
    return c;
  };
  EXPECT_EQ(run({"--training.gamma", "0.5"}).gamma, 0.5);
  EXPECT_EQ(run({"--training.gamma", "5e-1"}).gamma, 0.5);
  EXPECT_EQ(run({"--training.gamma", "0"}).gamma, 0.0);
  EXPECT_EQ(run({"--training.tau", "+.25"}).tau, 0.25);
  ExpectUsage(
      [&] {
        run({"--training.tau", "0"});
      },
      "--training.tau: expected a number in (0, 1], got 0");
  ExpectUsage([&] { run({"--training.tau", "1.0001"}); },
              "--training.tau: expected a number in (0, 1], got 1.0001");
  ExpectUsage([&] { run({"--training.gamma", "nan"}); },
              "--training.gamma: expected a number in [0, 1), got nan");
  ExpectUsage([&] { run({"--training.gamma", "0.9x"}); },
              "--training.gamma: expected a number in [0, 1), got \"0.9x\"");
  ExpectUsage([&] { run({"--training.gamma", "0x1p-1"}); },
              "--training.gamma: expected a number in [0, 1), got \"0x1p-1\"");
  ExpectUsage([&] { run({"--training.gamma", "1e400"}); },
              "--training.gamma: expected a number in [0, 1), got 1e400 (not representable as a "
              "double)");
  ExpectUsage([&] { run({"--training.target_entropy", "-inf"}); },
              "--training.target_entropy: expected a finite number, got -inf");
}

TEST_F(SettingsTest, UnknownFlags) {
  ExpectUsage([&] { Flags({"--training.gama", "0.9"}); },
              "unknown flag --training.gama; did you mean --training.gamma?");
  ExpectUsage([&] { Flags({"--training.gama=0.9"}); },
              "unknown flag --training.gama; did you mean --training.gamma?");
  ExpectUsage(
      [&] {
        Flags({"--env-idd", "hopper"});
      },
      "unknown flag --env-idd; did you mean --env-id?");
  ExpectUsage(
      [&] {
        Flags({"--gamma", "0.9"});
      },
      "unknown flag --gamma; did you mean --training.gamma?");
  ExpectUsage([&] { Flags({"--training.batch-sise", "3"}); },
              "unknown flag --training.batch-sise; did you mean --training.batch_size?");
  ExpectUsage([&] { Flags({"--qqqqqqqqqq"}); }, "unknown flag --qqqqqqqqqq");
}

TEST_F(SettingsTest, MissingValueAndStrayArguments) {
  ExpectUsage([&] { Flags({"--training.batch_size"}); },
              "flag --training.batch_size is missing its value; expected an integer in [1, 4096]");
  ExpectUsage([&] { Flags({"--env.name", "--seed", "3"}); },
              "flag --env.name is missing its value; expected one of hopper, walker, cheetah");
  ExpectUsage([&] { Flags({"hopper"}); },
              "unexpected argument \"hopper\"; settings are given as --section.key value");
  ExpectUsage([&] { Flags({"-s", "1"}); },
              "unexpected argument \"-s\"; settings are given as --section.key value");
  ExpectUsage([&] { Flags({"--"}); },
              "unexpected argument \"--\"; settings are given as --section.key value");
  ExpectUsage([&] { Flags({"--seed", "1", "2"}); },
              "unexpected argument \"2\"; settings are given as --section.key value");
}

TEST_F(SettingsTest, FlagGivenTwice) {
  ExpectUsage([&] { Flags({"--seed", "1", "--seed", "2"}); }, "flag --seed is given twice");
  ExpectUsage([&] { Flags({"--seed", "1", "--system.seed", "2"}); },
              "flag --system.seed is given twice (as --seed and --system.seed)");
}

// ---- C5: one-of values and enums ----------------------------------------------------------------

TEST_F(SettingsTest, EnumNames) {
  Load("[model]\nname = \"sac\"\n");
  EXPECT_EQ(config_.algo, Algo::kSac);
  EXPECT_EQ(settings_.ToJson()["model"]["name"], "sac");
  Flags({"--model.name", "redq"});
  EXPECT_EQ(config_.algo, Algo::kRedq);
  EXPECT_EQ(settings_.ToJson()["model"]["name"], "redq");
  ExpectUsage([&] { Load("[model]\nname = \"pbca\"\n"); },
              "model.name in " + Path() +
                  ":2:8: expected one of sac, redq, pbac, got \"pbca\"; did you "
                  "mean pbac?");
  ExpectUsage([&] { Load("[model]\nname = \"PBAC\"\n"); },
              "model.name in " + Path() + ":2:8: expected one of sac, redq, pbac, got \"PBAC\"");
  ExpectUsage(
      [&] { Load("[model]\nname = 7\n"); },
      "model.name in " + Path() + ":2:8: expected one of sac, redq, pbac, got an integer 7");
  Settings s;
  Config c;
  Register(s, c);
  ExpectUsage([&] { s.ApplyFlags(std::vector<std::string>{"--model.name", "xyzzy"}); },
              "--model.name: expected one of sac, redq, pbac, got \"xyzzy\"");
}

TEST_F(SettingsTest, StringChoices) {
  ExpectUsage(
      [&] {
        Flags({"--env.name", "hoper"});
      },
      "--env.name: expected one of hopper, walker, cheetah, got \"hoper\"; did you mean hopper?");
  ExpectUsage(
      [&] { Load("[env]\nname = \"walkre\"\n"); },
      "env.name in " + Path() +
          ":2:8: expected one of hopper, walker, cheetah, got \"walkre\"; did you mean walker?");
  Flags({"--env.name=cheetah"});
  EXPECT_EQ(config_.env_name, "cheetah");
}

// ---- optional values ----------------------------------------------------------------------------

TEST_F(SettingsTest, OptionalValues) {
  EXPECT_EQ(settings_.ToJson()["training"]["target_entropy"], nullptr);
  Load("[training]\ntarget_entropy = -3\nmax_grad_norm = \"none\"\n");
  ASSERT_TRUE(config_.target_entropy.has_value());
  EXPECT_EQ(*config_.target_entropy, -3.0);
  EXPECT_FALSE(config_.max_grad_norm.has_value());
  EXPECT_EQ(settings_.ToJson()["training"]["target_entropy"], -3.0);
  EXPECT_EQ(settings_.ToJson()["training"]["max_grad_norm"], nullptr);
  Flags({"--training.target_entropy", "none", "--training.max_grad_norm=0.5"});
  EXPECT_FALSE(config_.target_entropy.has_value());
  EXPECT_EQ(config_.max_grad_norm, 0.5);
  ExpectUsage([&] { Flags({"--training.max_grad_norm", "-1"}); },
              "--training.max_grad_norm: expected a number > 0 or \"none\", got -1");
  ExpectUsage([&] { Flags({"--training.target_entropy", "auto"}); },
              "--training.target_entropy: expected a number or \"none\", got \"auto\"");
}

// ---- help and registration ----------------------------------------------------------------------

TEST_F(SettingsTest, HelpText) {
  const std::string help = settings_.HelpText();
  auto has = [&](const std::string& part) {
    EXPECT_NE(help.find(part), std::string::npos) << "missing " << part << " in\n" << help;
  };
  has("[training]\n");
  has("--training.batch_size INT");
  has("minibatch size (default 256; in [1, 4096])");
  has("discount (default 0.99; in [0, 1))");
  has("Polyak factor (default 0.005; in (0, 1])");
  has("env steps (default 1000000; >= 1; alias --total-timesteps)");
  has("--[no-]training.autotune");
  has("tune the entropy coefficient (default true)");
  has("--training.target_entropy NUM|none");
  has("entropy target (default none)");
  has("gradient clip (default 10; > 0)");
  has("--env.name NAME");
  has("task id (default \"hopper\"; one of hopper, walker, cheetah; alias --env-id)");
  has("algorithm (default pbac; one of sac, redq, pbac)");
  has("master seed (default 1; >= 0; alias --seed)");
  // Top-level keys come before the first section; sections in registration order.
  EXPECT_LT(help.find("--[no-]verbose"), help.find("[env]"));
  EXPECT_LT(help.find("[env]"), help.find("[training]"));
  EXPECT_LT(help.find("[training]"), help.find("[system]"));
  EXPECT_LT(help.find("[model]"), help.find("[logging]"));
}

TEST_F(SettingsTest, DescribeKeyIsThePartsOfItsHelpLine) {
  const Settings::KeyHelp batch = settings_.DescribeKey("training.batch_size");
  EXPECT_EQ(batch.flag, "--training.batch_size INT");
  EXPECT_EQ(batch.help, "minibatch size");
  EXPECT_EQ(batch.default_text, "256");
  EXPECT_EQ(batch.range, "in [1, 4096]");
  EXPECT_EQ(settings_.DescribeKey("env.name").default_text, "\"hopper\"");
  EXPECT_EQ(settings_.DescribeKey("env.name").range, "");
  EXPECT_EQ(settings_.DescribeKey("training.autotune").flag, "--[no-]training.autotune");
  EXPECT_EQ(settings_.DescribeKey("system.seed").range, ">= 0");
}

TEST(SettingsRegistration, MisuseIsInternalError) {
  Config c;
  ExpectInternal([&] {
    Settings s;
    s.AddInt("a.b.c", &c.seed, "");
  });
  ExpectInternal([&] {
    Settings s;
    s.AddInt("system.", &c.seed, "");
  });
  ExpectInternal([&] {
    Settings s;
    s.AddInt("system.seed", &c.seed, "");
    s.AddInt("system.seed", &c.num_envs, "");
  });
  ExpectInternal([&] {
    Settings s;
    s.AddInt("system.seed", &c.seed, "").Min(2);  // default 1 is outside
  });
  ExpectInternal([&] {
    Settings s;
    s.AddDouble("training.tau", &c.tau, "").Range(1, 0);
  });
  ExpectInternal([&] {
    Settings s;
    s.AddInt("system.num_envs", &c.num_envs, "").Max(std::int64_t{1} << 40);  // beyond int
  });
  ExpectInternal([&] {
    Settings s;
    s.AddString("env.name", &c.env_name, "").OneOf({"walker"});  // default not listed
  });
  ExpectInternal([&] {
    Settings s;
    s.AddAlias("seed", "system.seed");  // no such key
  });
  ExpectInternal([&] {
    Settings s;
    s.AddInt("system.seed", &c.seed, "");
    s.AddBool("system", &c.verbose, "");  // a key named like a section
  });
  ExpectInternal([&] {
    Settings s;
    Algo a = static_cast<Algo>(3);
    s.AddEnum("model.name", &a, {{"sac", Algo::kSac}}, "");  // default has no name
  });
  ExpectInternal([&] {
    Settings s;
    s.AddInt("system.seed", &c.seed, "");
    (void)s.Origin("system.sed");
  });
}

TEST(SettingsRegistration, MovedSettingsStillBind) {
  Config c;
  Settings a;
  Register(a, c);
  Settings b = std::move(a);
  b.ApplyFlags(std::vector<std::string>{"--seed", "3"});
  EXPECT_EQ(c.seed, 3);
}

// ---- checking values set in code (Mode::kCheckValues, RequireRegisteredRanges) -----------------

// RegisterSettings for Config, found by RequireRegisteredRanges through argument-dependent lookup.
void RegisterSettings(Settings& s, Config& c) { Register(s, c); }

TEST(SettingsCheckValues, EveryDeclaredRangeAndChoiceIsCheckedNamingTheKey) {
  EXPECT_NO_THROW(RequireRegisteredRanges(Config{}));
  const std::vector<std::pair<std::function<void(Config&)>, std::string>> cases = {
      {[](Config& c) { c.batch_size = 0; }, "training.batch_size = 0: expected an integer in [1, 4096]"},
      {[](Config& c) { c.batch_size = 4097; },
       "training.batch_size = 4097: expected an integer in [1, 4096]"},
      {[](Config& c) { c.gamma = 1; }, "training.gamma = 1: expected a number in [0, 1)"},
      {[](Config& c) { c.tau = 0; }, "training.tau = 0: expected a number in (0, 1]"},
      {[](Config& c) { c.tau = std::nan(""); }, "training.tau = nan: expected a number in (0, 1]"},
      {[](Config& c) { c.total_timesteps = 0; },
       "training.total_timesteps = 0: expected an integer >= 1"},
      {[](Config& c) { c.target_entropy = INFINITY; },
       "training.target_entropy = inf: expected a finite number"},
      {[](Config& c) { c.max_grad_norm = -1.0; },
       "training.max_grad_norm = -1: expected a number > 0 or \"none\""},
      {[](Config& c) { c.env_name = "ant"; },
       "env.name = \"ant\": expected one of hopper, walker, cheetah"},
      {[](Config& c) { c.algo = static_cast<Algo>(3); },
       "model.name = 3: expected one of sac, redq, pbac"},
  };
  for (const auto& [set, message] : cases) {
    Config c;
    set(c);
    ExpectUsage([&] { RequireRegisteredRanges(c); }, message);
  }
  // The edges that are allowed, and an unset optional.
  Config edges;
  edges.batch_size = 4096;
  edges.gamma = 0;
  edges.tau = 1;
  edges.max_grad_norm.reset();
  EXPECT_NO_THROW(RequireRegisteredRanges(edges));
}

TEST(SettingsCheckValues, TheFirstBadKeyInRegistrationOrderIsNamed) {
  Config c;
  c.num_envs = 0;  // registered after batch_size
  c.batch_size = 0;
  ExpectUsage([&] { RequireRegisteredRanges(c); },
              "training.batch_size = 0: expected an integer in [1, 4096]");
}

TEST(SettingsCheckValues, CheckModeTakesBadValuesWhereReadModeRefusesThemAsDefaults) {
  Config c;
  c.seed = -5;
  c.gamma = INFINITY;
  ExpectInternal([&] {
    Settings s;
    Register(s, c);
  });
  Settings check(Settings::Mode::kCheckValues);
  Register(check, c);
  ExpectUsage([&] { check.RequireValidValues(); }, "training.gamma = inf: expected a number in [0, 1)");
  EXPECT_EQ(c.gamma, INFINITY);  // checking changes nothing
  EXPECT_EQ(c.seed, -5);
}

// ---- one parsed TOML document, applied twice ------------------------------------------------------

TEST_F(SettingsTest, ATomlSourceIsParsedOnceAndAppliesToSeveralSettings) {
  const TomlSource source = TomlSource::ReadFile(
      Write("run.toml", "[model]\nname = \"redq\"\n[training]\nbatch_size = 64\n"));
  Write("run.toml", "not toml at all = = =\n");  // the document no longer depends on the file
  Settings first;
  Config first_config;
  first.AddEnum("model.name", &first_config.algo,
                {{"sac", Algo::kSac}, {"redq", Algo::kRedq}, {"pbac", Algo::kPbac}}, "algorithm");
  first.IgnoreUnknownKeys();
  first.LoadToml(source);
  EXPECT_EQ(first_config.algo, Algo::kRedq);
  settings_.LoadToml(source);
  EXPECT_EQ(config_.batch_size, 64);
  EXPECT_EQ(settings_.Origin("training.batch_size").where, Path() + ":4:1");
  ExpectUsagePrefix([&] { (void)TomlSource::Parse("a = = 1", "inline.toml"); },
                    "invalid TOML in inline.toml:1:");
  ExpectUsagePrefix([&] { (void)TomlSource::ReadFile((dir_ / "missing.toml").string()); },
                    "cannot read config file " + (dir_ / "missing.toml").string());
}

// ---- a resolved configuration as JSON -----------------------------------------------------------

TEST_F(SettingsTest, LoadJsonTakesWhatToJsonWrote) {
  Config other;
  other.env_name = "walker";
  other.batch_size = 64;
  other.gamma = 0.1 + 0.2;  // not a short decimal: the value, not a text of it, travels
  other.autotune = false;
  other.target_entropy = -2.5;
  other.max_grad_norm.reset();
  other.seed = std::int64_t{1} << 40;
  other.algo = Algo::kRedq;
  Settings written;
  Register(written, other);
  settings_.LoadJson(written.ToJson(), "config.json");
  EXPECT_EQ(settings_.ToJson(), written.ToJson());
  EXPECT_EQ(config_.gamma, 0.1 + 0.2);
  EXPECT_EQ(config_.seed, std::int64_t{1} << 40);
  EXPECT_FALSE(config_.max_grad_norm.has_value());
  EXPECT_EQ(config_.algo, Algo::kRedq);
  EXPECT_EQ(settings_.Origin("training.gamma").source, SettingSource::kFile);
  EXPECT_EQ(settings_.Origin("training.gamma").where, "config.json");
  settings_.LoadJson(nlohmann::json::parse(R"({"verbose": true, "training": {"tau": 1}})"), "j");
  EXPECT_TRUE(config_.verbose);
  EXPECT_EQ(config_.tau, 1.0);  // an integer for a number key
}

TEST_F(SettingsTest, LoadJsonIsStrictAndAllOrNothing) {
  const auto load = [&](const char* text) {
    return [this, text] { settings_.LoadJson(nlohmann::json::parse(text), "config.json"); };
  };
  ExpectUsage(load(R"({"training": {"batch_size": 64, "gama": 0.9}})"),
              "unknown key training.gama in config.json");
  EXPECT_EQ(config_.batch_size, 256);  // nothing changed
  ExpectUsage(load(R"({"training": {"batch_size": 1.5}})"),
              "training.batch_size in config.json: expected an integer in [1, 4096], got a float "
              "1.5");
  ExpectUsage(load(R"({"training": {"batch_size": 18446744073709551615}})"),
              "training.batch_size in config.json: expected an integer in [1, 4096], got an "
              "integer 18446744073709551615");
  ExpectUsage(load(R"({"training": {"batch_size": 0}})"),
              "training.batch_size in config.json: expected an integer in [1, 4096], got 0");
  ExpectUsage(load(R"({"training": {"gamma": null}})"),
              "training.gamma in config.json: expected a number in [0, 1), got null");
  ExpectUsage(load(R"({"training": {"autotune": "yes"}})"),
              "training.autotune in config.json: expected a boolean, got a string \"yes\"");
  ExpectUsage(load(R"({"model": {"name": "ppo"}})"),
              "model.name in config.json: expected one of sac, redq, pbac, got \"ppo\"");
  ExpectUsage(load("[1, 2]"), "config.json: expected an object of sections, got an array");
  Settings lenient;
  Config c;
  Register(lenient, c);
  lenient.IgnoreUnknownKeys();
  lenient.LoadJson(nlohmann::json::parse(R"({"other": {"x": 1}, "system": {"seed": 4}})"), "j");
  EXPECT_EQ(c.seed, 4);
}

// ---- typed access by key ------------------------------------------------------------------------

TEST_F(SettingsTest, SetIntIsRangeCheckedAndRecordsTheFlag) {
  EXPECT_TRUE(settings_.Has("training.batch_size"));
  EXPECT_FALSE(settings_.Has("training.batch"));
  settings_.SetInt("training.batch_size", 64, "--batch-size");
  EXPECT_EQ(config_.batch_size, 64);
  EXPECT_EQ(settings_.GetInt("training.batch_size"), 64);
  EXPECT_EQ(settings_.Origin("training.batch_size").where, "--batch-size");
  EXPECT_EQ(settings_.GetInt("training.total_timesteps"), 1'000'000);
  ExpectUsage([&] { settings_.SetInt("training.batch_size", 0, "--batch-size"); },
              "training.batch_size: expected an integer in [1, 4096], got 0");
  EXPECT_EQ(config_.batch_size, 64);
  ExpectInternal([&] { settings_.SetInt("training.gamma", 1, "--gamma"); });  // not an integer
  ExpectInternal([&] { (void)settings_.GetInt("training.batch"); });
}

}  // namespace
}  // namespace pbac::core
