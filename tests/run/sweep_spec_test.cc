// The sweep grid: lists, the sweep file, expansion into validated runs, the manifest and the
// state of each run read from its run folder.
#include "run/sweep_spec.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
#include "core/checkpoint_store.h"
#include "core/error.h"
#include "run/sweep_state.h"

namespace pbac::run {
namespace {

namespace fs = std::filesystem;

// The message of the core::Error that `fn` throws, checking its kind.
template <typename Fn>
std::string ErrorOf(Fn&& fn, core::ErrorKind kind = core::ErrorKind::kUsage) {
  try {
    fn();
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), kind) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no error";
  return "";
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           fmt::format("pbac_sweep_{}_{}", ::getpid(),
                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path Write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  fs::path dir_;
};

TEST(SweepLists, SeedsTakeRangesAndLists) {
  EXPECT_EQ(ParseSeedList("1-5", "--seeds"), (std::vector<int64_t>{1, 2, 3, 4, 5}));
  EXPECT_EQ(ParseSeedList("3", "--seeds"), (std::vector<int64_t>{3}));
  EXPECT_EQ(ParseSeedList("1-3,7,10-11", "--seeds"), (std::vector<int64_t>{1, 2, 3, 7, 10, 11}));
  EXPECT_EQ(ParseSeedList("0", "--seeds"), (std::vector<int64_t>{0}));
}

TEST(SweepLists, BadSeedListsAreRefusedNamingTheProblem) {
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("1,,2", "--seeds"); }), "an empty item"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("", "--seeds"); }), "an empty item"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("1-3,2", "--seeds"); }), "seed 2 is listed twice"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("5-1", "--seeds"); }), "the range 5-1 goes down"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("a", "--seeds"); }), "\"a\" is not a seed"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("-3", "--seeds"); }), "is not a seed"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("1-2x", "--seeds"); }), "\"2x\" is not a seed"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSeedList("1-1000000", "--seeds"); }), "more than 100000"));
}

TEST(SweepLists, NamesRefuseEmptyAndRepeatedItems) {
  EXPECT_EQ(ParseNameList("pbac,sac", "--algos"), (std::vector<std::string>{"pbac", "sac"}));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseNameList("pbac,", "--algos"); }), "--algos \"pbac,\": an empty item"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseNameList("sac,pbac,sac", "--algos"); }), "\"sac\" is listed twice"));
}

TEST(SweepLists, SetFlagsAndReservedKeys) {
  const SweepKey k = ParseSetFlag("model.num_critics=5,10");
  EXPECT_EQ(k.key, "model.num_critics");
  EXPECT_EQ(k.values, (std::vector<std::string>{"5", "10"}));
  EXPECT_EQ(ParseSetFlag("--training.tau=0.01").key, "training.tau");
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSetFlag("model.num_critics"); }), "expected KEY=VALUE"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSetFlag("=3"); }), "expected KEY=VALUE"));
  EXPECT_TRUE(Contains(ErrorOf([] { ParseSetFlag("training.tau="); }), "an empty item"));
  for (const char* reserved : {"model.name=sac", "env.name=hopper", "env-id=hopper", "seed=3",
                               "system.seed=3", "system.threads=2"}) {
    EXPECT_TRUE(Contains(ErrorOf([&] { ParseSetFlag(reserved); }), "the sweep sets this key itself"))
        << reserved;
  }
  SweepSpec spec;
  spec.SetKey(ParseSetFlag("training.tau=0.01"));
  spec.SetKey(ParseSetFlag("training.gamma=0.9,0.99"));
  spec.SetKey(ParseSetFlag("training.tau=0.02"));  // the later one replaces, in place
  ASSERT_EQ(spec.set.size(), 2u);
  EXPECT_EQ(spec.set[0].key, "training.tau");
  EXPECT_EQ(spec.set[0].values, (std::vector<std::string>{"0.02"}));
}

TEST_F(TempDir, SweepFileReadsListsAndNestedOrQuotedKeys) {
  const fs::path file = Write("s.toml", R"(
algos = ["pbac", "sac"]
envs = "pendulum,cartpole-swingup"
seeds = [1, 2, 4]
[set]
"training.max_steps" = 2000
"model.critic_hidden_dim" = [16, 32]
[set.training]
warmup_steps = 100
tau = 0.5
[set.logging]
progress = false
)");
  SweepSpec spec;
  LoadSweepFile(file, spec);
  EXPECT_EQ(spec.algos, (std::vector<std::string>{"pbac", "sac"}));
  EXPECT_EQ(spec.envs, (std::vector<std::string>{"pendulum", "cartpole-swingup"}));
  EXPECT_EQ(spec.seeds, (std::vector<int64_t>{1, 2, 4}));
  std::map<std::string, std::vector<std::string>> keys;
  for (const SweepKey& k : spec.set) keys[k.key] = k.values;
  EXPECT_EQ(keys["training.max_steps"], (std::vector<std::string>{"2000"}));
  EXPECT_EQ(keys["model.critic_hidden_dim"], (std::vector<std::string>{"16", "32"}));
  EXPECT_EQ(keys["training.warmup_steps"], (std::vector<std::string>{"100"}));
  EXPECT_EQ(keys["training.tau"], (std::vector<std::string>{"0.5"}));
  EXPECT_EQ(keys["logging.progress"], (std::vector<std::string>{"false"}));
}

TEST_F(TempDir, BadSweepFilesNameTheFileAndKey) {
  SweepSpec spec;
  const auto error = [&](const std::string& text) {
    const fs::path f = Write("bad.toml", text);
    return ErrorOf([&] { LoadSweepFile(f, spec); });
  };
  EXPECT_TRUE(Contains(error("algo = [\"sac\"]\n"), "bad.toml: algo: unknown key (did you mean algos?)"));
  EXPECT_TRUE(Contains(error("algos = [1]\n"), "algos: expected an array of names"));
  EXPECT_TRUE(Contains(error("seeds = [1.5]\n"), "seeds: expected integers"));
  EXPECT_TRUE(Contains(error("seeds = \"3-1\"\n"), "goes down"));
  EXPECT_TRUE(Contains(error("[set]\n\"model.name\" = \"sac\"\n"), "set.model.name: the sweep sets this key itself"));
  EXPECT_TRUE(Contains(error("[set]\n\"training.tau\" = []\n"), "the array is empty"));
  EXPECT_TRUE(Contains(error("[set]\n\"training.tau\" = [0.1, 0.1]\n"), "listed twice"));
  EXPECT_TRUE(Contains(error("[set]\n\"training.tau\" = [[0.1]]\n"), "expected a string, number or boolean"));
  EXPECT_TRUE(Contains(error("algos = [\n"), "bad.toml"));
  EXPECT_TRUE(Contains(ErrorOf([&] { LoadSweepFile(dir_ / "none.toml", spec); }), "none.toml"));
}

SweepSpec SmallSpec() {
  SweepSpec spec;
  spec.algos = {"sac", "td3"};
  spec.envs = {"pendulum"};
  spec.seeds = {1, 2};
  spec.SetKey(ParseSetFlag("training.max_steps=500"));
  spec.SetKey(ParseSetFlag("training.warmup_steps=100"));
  spec.SetKey(ParseSetFlag("model.critic_hidden_dim=16,32"));
  spec.SetKey(ParseSetFlag("logging.result_path=some/where"));
  return spec;
}

TEST(ExpandSweep, SeedMajorOrderCrossedKeysInIdsAndResolvedConfigs) {
  const std::vector<SweepRun> runs = ExpandSweep(SmallSpec(), 2);
  ASSERT_EQ(runs.size(), 8u);
  const std::vector<std::string> want = {
      "pendulum/sac/model.critic_hidden_dim=16/seed_001", "pendulum/sac/model.critic_hidden_dim=32/seed_001",
      "pendulum/td3/model.critic_hidden_dim=16/seed_001", "pendulum/td3/model.critic_hidden_dim=32/seed_001",
      "pendulum/sac/model.critic_hidden_dim=16/seed_002", "pendulum/sac/model.critic_hidden_dim=32/seed_002",
      "pendulum/td3/model.critic_hidden_dim=16/seed_002", "pendulum/td3/model.critic_hidden_dim=32/seed_002"};
  for (size_t i = 0; i < runs.size(); ++i) EXPECT_EQ(runs[i].id, want[i]);
  const SweepRun& r = runs[5];
  EXPECT_EQ(r.algo, "sac");
  EXPECT_EQ(r.seed, 2);
  EXPECT_EQ(r.max_steps, 500);
  EXPECT_EQ(r.seed_dir, fs::path("some/where/pendulum/sac/seed_002"));
  EXPECT_EQ(r.config["model"]["critic_hidden_dim"], 32);
  EXPECT_EQ(r.config["model"]["name"], "sac");
  EXPECT_EQ(r.config["system"]["threads"], 2);
  EXPECT_EQ(r.config["system"]["seed"], 2);
  EXPECT_EQ(r.config["training"]["max_steps"], 500);
  ASSERT_EQ(r.crossed.size(), 1u);
  EXPECT_EQ(r.crossed[0], (std::pair<std::string, std::string>{"model.critic_hidden_dim", "32"}));
  // The record survives the manifest's JSON.
  const SweepRun back = SweepRun::FromJson(r.ToJson());
  EXPECT_EQ(back.ToJson(), r.ToJson());
}

// Variants run one at a time (not crossed with each other), each overriding [set] for its runs.
TEST_F(TempDir, VariantsRunOneAtATimeAndOverrideSet) {
  const fs::path file = Write("v.toml", R"(
algos = ["pbac"]
envs = ["pendulum"]
seeds = "1-2"
[set]
"training.max_steps" = 500
"training.warmup_steps" = 100
"model.num_critics" = 4
"model.critic_hidden_dim" = [16, 32]
[variants.full]
[variants.no_kl]
"model.loss_kl_term" = false
[variants.k2]
model.num_critics = 2
)");
  SweepSpec spec;
  LoadSweepFile(file, spec);
  ASSERT_EQ(spec.variants.size(), 3u);
  const std::vector<SweepRun> runs = ExpandSweep(spec, 1);
  ASSERT_EQ(runs.size(), 2u * 3u * 2u);  // seeds x variants x crossed widths
  // Variants in name order (TOML tables are unordered), the crossed keys inside each.
  EXPECT_EQ(runs[0].id, "pendulum/pbac/variant=full/model.critic_hidden_dim=16/seed_001");
  EXPECT_EQ(runs[3].id, "pendulum/pbac/variant=k2/model.critic_hidden_dim=32/seed_001");
  EXPECT_EQ(runs[4].id, "pendulum/pbac/variant=no_kl/model.critic_hidden_dim=16/seed_001");
  EXPECT_EQ(runs[6].id, "pendulum/pbac/variant=full/model.critic_hidden_dim=16/seed_002");
  EXPECT_EQ(runs[0].config["model"]["loss_kl_term"], true);
  EXPECT_EQ(runs[0].config["model"]["num_critics"], 4);
  EXPECT_EQ(runs[4].config["model"]["loss_kl_term"], false);
  EXPECT_EQ(runs[4].config["model"]["num_critics"], 4);
  EXPECT_EQ(runs[3].config["model"]["num_critics"], 2);  // the variant wins over [set]
  EXPECT_EQ(runs[3].config["model"]["loss_kl_term"], true);
  EXPECT_EQ(runs[4].config["logging"]["label"], "pbac:no_kl");  // the report's group name
  ASSERT_EQ(runs[4].crossed.size(), 2u);
  EXPECT_EQ(runs[4].crossed[0], (std::pair<std::string, std::string>{"variant", "no_kl"}));
  EXPECT_EQ(SweepRun::FromJson(runs[4].ToJson()).ToJson(), runs[4].ToJson());
  EXPECT_EQ(spec.ToJson()["variants"]["no_kl"]["model.loss_kl_term"], "false");

  const auto error = [&](const std::string& text) {
    const fs::path f = Write("bad_variant.toml", "algos = [\"pbac\"]\nenvs = [\"pendulum\"]\nseeds = \"1\"\n" + text);
    SweepSpec s;
    return ErrorOf([&] {
      LoadSweepFile(f, s);
      ExpandSweep(s, 1);
    });
  };
  EXPECT_TRUE(Contains(error("[variants.a]\n\"model.num_critics\" = [2, 3]\n"),
                       "variants.a.model.num_critics: a variant fixes one value"));
  EXPECT_TRUE(Contains(error("[set]\n\"model.num_critics\" = [2, 3]\n[variants.a]\n\"model.num_critics\" = 5\n"),
                       "variant a fixes model.num_critics, which [set] crosses"));
  EXPECT_TRUE(Contains(error("variants = 3\n"), "expected tables [variants.NAME]"));
  EXPECT_TRUE(Contains(error("[variants.a]\n\"model.nope\" = 1\n"), "model.nope"));
}

TEST(ExpandSweep, EveryRunIsValidatedBeforeAnythingRuns) {
  SweepSpec spec = SmallSpec();
  spec.SetKey(ParseSetFlag("training.eval_episodes=5,0"));  // 0 is out of range
  const std::string e = ErrorOf([&] { ExpandSweep(spec, 1); });
  EXPECT_TRUE(Contains(e, "sweep run pendulum/sac/model.critic_hidden_dim=16/training.eval_episodes=0/"
                          "seed_001: --training.eval_episodes")) << e;
  spec = SmallSpec();
  spec.algos = {"sac", "nope"};
  EXPECT_TRUE(Contains(ErrorOf([&] { ExpandSweep(spec, 1); }), "nope"));
  spec = SmallSpec();
  spec.SetKey(ParseSetFlag("training.gama=0.9"));
  EXPECT_TRUE(Contains(ErrorOf([&] { ExpandSweep(spec, 1); }), "training.gama"));
  spec = SmallSpec();
  spec.seeds.clear();
  EXPECT_TRUE(Contains(ErrorOf([&] { ExpandSweep(spec, 1); }), "names no seed"));
  spec = SmallSpec();
  spec.envs.clear();
  EXPECT_TRUE(Contains(ErrorOf([&] { ExpandSweep(spec, 1); }), "names no task"));
}

// A run folder as pbac train leaves it: config.json, optionally a checkpoint and a summary.
void FakeRunFolder(const fs::path& dir, const nlohmann::json& config, bool checkpoint,
                   std::optional<int64_t> summary_steps) {
  fs::create_directories(dir);
  std::ofstream(dir / "config.json") << nlohmann::json{{"config", config}, {"provenance", {}}}.dump();
  if (checkpoint) {
    core::CheckpointWriter w;
    core::AddValue<int64_t>(w, "x", 1);
    core::CheckpointStore(dir / "checkpoints", 2).Save(w, 100);
  }
  if (summary_steps) std::ofstream(dir / "summary.json") << nlohmann::json{{"env_steps", *summary_steps}}.dump();
}

TEST_F(TempDir, RunStateComesFromTheFoldersWithTheSameConfig) {
  SweepSpec spec = SmallSpec();
  spec.SetKey(ParseSetFlag(fmt::format("logging.result_path={}", (dir_ / "runs").string())));
  std::vector<SweepRun> runs = ExpandSweep(spec, 1);
  const SweepRun& r = runs[0];
  EXPECT_EQ(FindRunOnDisk(r).state, RunState::kPending);
  nlohmann::json other = r.config;
  other["training"]["gamma"] = 0.5;
  FakeRunFolder(r.seed_dir / "20260101-000000-aaaa", other, true, std::nullopt);  // another config
  EXPECT_EQ(FindRunOnDisk(r).state, RunState::kPending);
  FakeRunFolder(r.seed_dir / "20260101-000001-bbbb", r.config, false, std::nullopt);  // nothing saved
  EXPECT_EQ(FindRunOnDisk(r).state, RunState::kPending);
  FakeRunFolder(r.seed_dir / "20260101-000002-cccc", r.config, true, std::nullopt);
  RunStatus s = FindRunOnDisk(r);
  EXPECT_EQ(s.state, RunState::kResumable);
  EXPECT_EQ(s.run_dir.filename(), "20260101-000002-cccc");
  FakeRunFolder(r.seed_dir / "20260101-000003-dddd", r.config, true, 300);  // finished short
  s = FindRunOnDisk(r);
  EXPECT_EQ(s.state, RunState::kResumable);
  EXPECT_EQ(s.run_dir.filename(), "20260101-000003-dddd");
  EXPECT_EQ(s.steps, 300);
  FakeRunFolder(r.seed_dir / "20260101-000000-eeee", r.config, false, 500);  // older but done
  s = FindRunOnDisk(r);
  EXPECT_EQ(s.state, RunState::kDone);
  EXPECT_EQ(s.run_dir.filename(), "20260101-000000-eeee");
  std::ofstream(r.seed_dir / "20260101-000000-eeee" / "summary.json") << "{ damaged";
  EXPECT_EQ(FindRunOnDisk(r).state, RunState::kResumable);  // a damaged summary is not "done"
}

TEST_F(TempDir, ManifestRoundTripAndRecordedFailures) {
  const std::vector<SweepRun> runs = ExpandSweep(SmallSpec(), 1);
  Manifest m{SmallSpec().ToJson(), 1, runs, std::vector<RunStatus>(runs.size())};
  m.status[1] = {.state = RunState::kFailed, .exit_code = 5, .error = "pbac: diverged", .attempts = 2};
  WriteManifest(dir_, m);
  const std::optional<Manifest> back = ReadManifest(dir_);
  ASSERT_TRUE(back.has_value());
  ASSERT_EQ(back->runs.size(), runs.size());
  EXPECT_EQ(back->runs[3].ToJson(), runs[3].ToJson());
  EXPECT_EQ(back->status[1].state, RunState::kFailed);
  EXPECT_EQ(back->status[1].exit_code, 5);
  EXPECT_EQ(back->status[1].error, "pbac: diverged");
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(ManifestPath(dir_)));
  EXPECT_EQ(j["counts"]["failed"], 1);
  EXPECT_EQ(j["counts"]["pending"], 7);

  // A recorded failure stands (the folders know nothing of it) unless retried.
  std::vector<RunStatus> now = CurrentStatus(runs, back, false);
  EXPECT_EQ(now[1].state, RunState::kFailed);
  EXPECT_EQ(now[1].attempts, 2);
  EXPECT_EQ(now[0].state, RunState::kPending);
  now = CurrentStatus(runs, back, true);
  EXPECT_EQ(now[1].state, RunState::kPending);
  EXPECT_EQ(now[1].attempts, 2);

  EXPECT_FALSE(ReadManifest(dir_ / "elsewhere").has_value());
  std::ofstream(ManifestPath(dir_)) << "{\"schema\": \"pbac-sweep-manifest\", \"version\": 1}";
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadManifest(dir_); }, core::ErrorKind::kInputData),
                       "not a complete sweep manifest"));
  std::ofstream(ManifestPath(dir_)) << "[1, 2";
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadManifest(dir_); }, core::ErrorKind::kInputData),
                       "is not a pbac sweep manifest"));
}

}  // namespace
}  // namespace pbac::run
