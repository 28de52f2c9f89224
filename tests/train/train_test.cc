// The training loop and the run folder: statistics, determinism across thread counts and
// seeds, file layout, phase timing, checkpoints (stop anywhere, load, continue exactly), and
// evaluation success with training.stop_when_solved (on a scripted task whose success the test
// decides).
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "agents/registry.h"
#include "run/run_writer.h"
#include "agents/train/statistics.h"
#include "agents/train/trainer.h"
#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/settings.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"

namespace pbac::train {
namespace {

namespace fs = std::filesystem;

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Statistics, InterquartileMeanIsScipyTrimMean) {
  // scipy.stats.trim_mean([1..10], 0.25) drops 2 from each end: mean(3..8) = 5.5.
  const std::vector<double> ten = {10, 1, 9, 2, 8, 3, 7, 4, 6, 5};
  EXPECT_DOUBLE_EQ(InterquartileMean(ten), 5.5);
  // n = 7: floor(1.75) = 1 cut per side.
  const std::vector<double> seven = {100, -50, 1, 2, 3, 4, 5};
  EXPECT_DOUBLE_EQ(InterquartileMean(seven), (1 + 2 + 3 + 4 + 5) / 5.0);
  // n = 3: nothing cut.
  const std::vector<double> three = {1, 2, 6};
  EXPECT_DOUBLE_EQ(InterquartileMean(three), 3.0);
  EXPECT_EQ(InterquartileMean({}), 0.0);
}

TEST(Statistics, NormalizedAreaUnderCurve) {
  const std::vector<double> x = {0, 10, 30}, y = {0, 10, 10};
  // (0.5·10·10 + 20·10) / 30 = 250 / 30
  EXPECT_DOUBLE_EQ(NormalizedAreaUnderCurve(x, y), 250.0 / 30.0);
  const std::vector<double> one_x = {5}, one_y = {3};
  EXPECT_DOUBLE_EQ(NormalizedAreaUnderCurve(one_x, one_y), 3.0);
}

// `algorithm` at its defaults with small networks: width 16, 3 critics where the count is a key
// (the trainer configs below give it batch 32).
std::unique_ptr<agents::AgentConfig> SmallAgent(const std::string& algorithm = "pbac") {
  std::unique_ptr<agents::AgentConfig> config = agents::MakeAgentConfig(algorithm);
  core::Settings settings;
  config->Register(settings);
  std::vector<std::string> flags;
  for (const std::string& key : settings.Keys()) {
    if (key.ends_with("_hidden_dim")) flags.push_back("--" + key + "=16");
    if (key == "model.num_critics") flags.push_back("--model.num_critics=3");
  }
  settings.ApplyFlags(flags);
  config->Validate();
  return config;
}
std::unique_ptr<agents::AgentConfig> SmallPbac() { return SmallAgent("pbac"); }

// Trains briefly and returns the run folder.
fs::path ShortRun(const fs::path& root, uint64_t seed, int threads, int64_t steps = 1200) {
  auto task = vecenv::MakeTask("cartpole-swingup");
  const TrainerConfig tc{.total_timesteps = steps, .warmup_steps = 400, .num_envs = 2,
                         .updates_per_step = 0.5, .eval_frequency = 600, .eval_episodes = 2,
                         .batch_size = 32, .buffer_size = 5000, .seed = seed};
  Trainer trainer(task, tc, *SmallPbac());
  run::RunInfo info{"cartpole-swingup", "pbac", seed, {{"seed", seed}}, {{"threads", threads}}};
  run::RunWriter writer(root, info, /*log_every_updates=*/25);
  core::ThreadPool pool(threads);
  const TrainResult result = trainer.Run(pool, &writer);
  EXPECT_EQ(result.env_steps, steps);
  EXPECT_EQ(result.updates, (steps - 400) / 2);  // 0.5 per transition after the warm-up
  EXPECT_EQ(result.evals.size(), static_cast<size_t>(steps / 600 + 1));  // 0, 600, ...
  writer.Finish(result);
  return writer.dir();
}

class TrainRunTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("pbac_train_test_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
};

TEST_F(TrainRunTest, ByteIdenticalForThreadCountsAndRepeats) {
  const fs::path a = ShortRun(root_ / "a", 7, 1);
  const fs::path b = ShortRun(root_ / "b", 7, 2);
  const fs::path c = ShortRun(root_ / "c", 7, 2);
  const fs::path other_seed = ShortRun(root_ / "d", 8, 2);
  for (const char* file : {"metrics.jsonl", "eval.csv"}) {
    const std::string base = ReadFile(a / file);
    EXPECT_GT(base.size(), 100u) << file;
    EXPECT_EQ(base, ReadFile(b / file)) << file << ": 1 vs 2 threads";
    EXPECT_EQ(base, ReadFile(c / file)) << file << ": repeated run";
    EXPECT_NE(base, ReadFile(other_seed / file)) << file << ": another seed";
  }
}

TEST_F(TrainRunTest, RunFolderHasTheDocumentedFiles) {
  const fs::path dir = ShortRun(root_, 3, 2, /*steps=*/2400);
  EXPECT_EQ(dir.parent_path().filename(), "seed_003");
  EXPECT_EQ(dir.parent_path().parent_path().filename(), "pbac");
  EXPECT_EQ(dir.parent_path().parent_path().parent_path().filename(), "cartpole-swingup");
  // metrics.jsonl: the schema first, then one JSON object per line with a step.
  std::ifstream metrics(dir / "metrics.jsonl");
  std::string line;
  std::getline(metrics, line);
  EXPECT_TRUE(nlohmann::json::parse(line).contains("schema"));
  int episodes = 0, losses = 0, evals = 0;
  while (std::getline(metrics, line)) {
    const auto j = nlohmann::json::parse(line);
    ASSERT_TRUE(j.contains("step"));
    episodes += j.contains("charts/episodic_return");
    losses += j.contains("losses/critic_loss");
    evals += j.contains("eval/mean_return");
  }
  EXPECT_EQ(episodes, 2);  // each of the 2 envs ends one 1000-step episode in 1200 steps
  EXPECT_EQ(losses, 1000 / 25);
  EXPECT_EQ(evals, 5);
  // eval.csv: header + 2 episodes x 5 evaluations, each a full 1000-step episode.
  std::ifstream eval(dir / "eval.csv");
  std::getline(eval, line);
  EXPECT_EQ(line, "step,episode,return,length");
  int rows = 0;
  while (std::getline(eval, line)) {
    ++rows;
    EXPECT_NE(line.find(",1000"), std::string::npos) << line;
  }
  EXPECT_EQ(rows, 10);
  // episodes.csv: SB3 monitor layout.
  std::ifstream monitor(dir / "episodes.csv");
  std::getline(monitor, line);
  EXPECT_EQ(line[0], '#');
  EXPECT_TRUE(nlohmann::json::parse(line.substr(1)).contains("t_start"));
  std::getline(monitor, line);
  EXPECT_EQ(line, "r,l,t");
  int monitor_rows = 0;
  while (std::getline(monitor, line)) ++monitor_rows;
  EXPECT_EQ(monitor_rows, 2);
  const auto summary = nlohmann::json::parse(ReadFile(dir / "summary.json"));
  for (const char* key : {"final_mean_return", "final_iqm_return", "normalized_auc", "env_steps",
                          "physics_resets", "timing"}) {
    EXPECT_TRUE(summary.contains(key)) << key;
  }
  EXPECT_TRUE(fs::exists(dir / "config.json"));
  EXPECT_TRUE(fs::exists(dir / "timing.jsonl"));
}

// A PhaseTimer only reads the clock: a timed run gives the same evaluations, episodes and
// update count as an untimed one, and the phases cover the loop.
TEST(TrainerPhaseTimer, TimedRunEqualsUntimedRun) {
  auto task = vecenv::MakeTask("cartpole-swingup");
  const TrainerConfig tc{.total_timesteps = 600, .warmup_steps = 200, .num_envs = 2,
                         .updates_per_step = 0.5, .eval_frequency = 300, .eval_episodes = 2,
                         .batch_size = 32, .buffer_size = 1000, .seed = 7};
  core::ThreadPool pool(2);
  Trainer untimed(task, tc, *SmallPbac()), timed(task, tc, *SmallPbac());
  const TrainResult a = untimed.Run(pool);
  core::PhaseTimer timer(kTrainPhaseNames);
  const TrainResult b = timed.Run(pool, nullptr, &timer);
  ASSERT_EQ(a.evals.size(), b.evals.size());
  for (size_t i = 0; i < a.evals.size(); ++i) {
    EXPECT_EQ(a.evals[i].global_step, b.evals[i].global_step);
    EXPECT_EQ(a.evals[i].returns, b.evals[i].returns);  // bit for bit
    EXPECT_EQ(a.evals[i].lengths, b.evals[i].lengths);
  }
  EXPECT_EQ(a.updates, b.updates);
  EXPECT_EQ(a.episodes, b.episodes);
  for (int p = 0; p < kNumTrainPhases; ++p) {
    EXPECT_GT(timer.count(p), 0) << timer.name(p);
  }
  EXPECT_GT(timer.total_seconds(), 0.0);
}

// ---- checkpoints: stop anywhere, save, load into a fresh trainer, continue -----------------------

// Every sink event, with exact bit patterns of the numbers.
class RecordingSink : public TrainSink {
 public:
  void OnEpisode(const EpisodeRecord& e) override {
    Add(fmt::format("episode {} {} {:a} {} {}", e.global_step, e.env, e.episode_return, e.length,
                    e.physics_reset));
  }
  void OnUpdate(int64_t step, int64_t update, std::span<const agents::Metric> metrics) override {
    std::string line = fmt::format("update {} {}", step, update);
    for (const agents::Metric& m : metrics) line += fmt::format(" {}={:a}", m.name, m.value);
    Add(line);
  }
  void OnEval(const EvalRecord& e) override {
    std::string line = fmt::format("eval {}", e.global_step);
    for (size_t i = 0; i < e.returns.size(); ++i) {
      line += fmt::format(" {:a}/{}", e.returns[i], e.lengths[i]);
      if (e.has_success()) line += fmt::format("/s{}", static_cast<int>(e.successes[i]));
    }
    Add(line);
  }
  void OnDiagnostics(const DiagnosticsRecord& d) override {
    std::string line = fmt::format("diagnostics {} {:a} {:a} {:a} {} {} {}", d.global_step,
                                   d.critic_std_probe, d.critic_std_batch, d.head_std_probe,
                                   d.episodes, d.rewarded_episodes, d.coverage_cells);
    for (const CoverageCell& c : d.cells) line += fmt::format(" {},{}:{}", c.x, c.y, c.visits);
    Add(line);
  }
  std::string text;

 private:
  void Add(const std::string& line) { text += line + "\n"; }
};

// Stops at its n-th poll (counting every StopRequested call); n = 0: never.
class StopAtPoll : public TrainControl {
 public:
  explicit StopAtPoll(int64_t n) : n_(n) {}
  bool StopRequested() override { return ++polls_ == n_; }
  int64_t polls() const { return polls_; }

 private:
  int64_t n_, polls_ = 0;
};

TrainerConfig CheckpointTestConfig() {
  return {.total_timesteps = 1200, .warmup_steps = 300, .num_envs = 2, .updates_per_step = 0.5,
          .eval_frequency = 400, .eval_episodes = 2, .batch_size = 32, .buffer_size = 5000, .seed = 5};
}

std::string SavedBytes(const Trainer& trainer, const fs::path& path) {
  core::CheckpointWriter w;
  trainer.SaveState(w);
  w.Commit(path);
  return ReadFile(path);
}

TEST(TrainerCheckpoint, StoppedSavedAndLoadedRunContinuesByteIdentically) {
  const fs::path dir = fs::temp_directory_path() / ("pbac_trainer_ckpt_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto task = vecenv::MakeTask("hopper");  // short episodes: resets inside the checkpointed state
  core::ThreadPool one(1), two(2);
  RecordingSink full_sink;
  StopAtPoll counter(0);
  Trainer full(task, CheckpointTestConfig(), *SmallPbac());
  const TrainResult full_result = full.Run(one, &full_sink, nullptr, &counter);
  ASSERT_FALSE(full_result.stopped);
  const std::string full_state = SavedBytes(full, dir / "full.pbac");
  const int64_t polls = counter.polls();
  ASSERT_GT(polls, 900);  // updates, evaluation steps and iterations
  // Stops in the warm-up, among updates, inside evaluations and near the end.
  for (int64_t stop : {int64_t{1}, int64_t{2}, int64_t{150}, polls / 3, polls / 2 + 7, polls - 3,
                       polls - 1}) {
    SCOPED_TRACE(stop);
    RecordingSink sink;
    StopAtPoll control(stop);
    Trainer first(task, CheckpointTestConfig(), *SmallPbac());
    ASSERT_TRUE(first.Run(one, &sink, nullptr, &control).stopped);
    const fs::path path = dir / "stopped.pbac";
    SavedBytes(first, path);
    Trainer resumed(task, CheckpointTestConfig(), *SmallPbac());
    EXPECT_EQ(resumed.LoadState(core::CheckpointReader::Open(path)), 0);
    EXPECT_EQ(resumed.global_step(), first.global_step());
    const TrainResult result = resumed.Run(two, &sink);
    EXPECT_FALSE(result.stopped);
    EXPECT_EQ(sink.text, full_sink.text);
    EXPECT_EQ(result.episodes, full_result.episodes);
    ASSERT_EQ(result.evals.size(), full_result.evals.size());
    EXPECT_EQ(SavedBytes(resumed, dir / "resumed.pbac"), full_state);
  }
  fs::remove_all(dir);
}

// Every registered algorithm through the same loop (G1 of ecosystem.md): run files
// byte-identical for 1 and 2 threads and for a repeated run, another seed differs; a run
// stopped mid-way, saved and loaded continues to the same events and the same final state.
// Small networks (width 16, batch 32, 3 critics where the count is a key), 2 envs, hopper
// (short episodes), 0.5 updates per transition after 300 warm-up steps.
class EveryAlgorithm : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryAlgorithm, DeterministicAcrossThreadsAndResumesExactly) {
  const std::string algorithm = GetParam();
  const fs::path dir = fs::temp_directory_path() /
                       fmt::format("pbac_every_algorithm_{}_{}", ::getpid(), algorithm);
  fs::remove_all(dir);
  auto task = vecenv::MakeTask("hopper");
  const std::unique_ptr<agents::AgentConfig> config = SmallAgent(algorithm);
  TrainerConfig tc = CheckpointTestConfig();
  tc.total_timesteps = 900;
  const auto run = [&](uint64_t seed, int threads, TrainControl* control, Trainer* into) {
    TrainerConfig c = tc;
    c.seed = seed;
    RecordingSink sink;
    core::ThreadPool pool(threads);
    if (into != nullptr) {
      into->Run(pool, &sink, nullptr, control);
      return sink.text;
    }
    Trainer trainer(task, c, *config);
    const TrainResult result = trainer.Run(pool, &sink, nullptr, control);
    EXPECT_EQ(result.updates, (tc.total_timesteps - tc.warmup_steps) / 2);
    return sink.text;
  };
  const std::string one = run(5, 1, nullptr, nullptr);
  EXPECT_GT(one.size(), 2000u);
  EXPECT_NE(one.find("update 302 1 critic_loss="), std::string::npos) << one.substr(0, 400);
  EXPECT_EQ(run(5, 2, nullptr, nullptr), one) << "1 vs 2 threads";
  EXPECT_EQ(run(5, 2, nullptr, nullptr), one) << "repeated";
  EXPECT_NE(run(6, 1, nullptr, nullptr), one) << "another seed";

  // Stopped among the updates, saved, loaded into a fresh trainer, continued on 2 threads.
  fs::create_directories(dir);
  Trainer first(task, tc, *config);
  StopAtPoll stop(400);
  RecordingSink sink;
  {
    core::ThreadPool pool(1);
    ASSERT_TRUE(first.Run(pool, &sink, nullptr, &stop).stopped);
  }
  SavedBytes(first, dir / "stopped.pbac");
  Trainer resumed(task, tc, *config);
  EXPECT_EQ(resumed.LoadState(core::CheckpointReader::Open(dir / "stopped.pbac")), 0);
  sink.text += run(5, 2, nullptr, &resumed);
  EXPECT_EQ(sink.text, one);
  Trainer full(task, tc, *config);
  run(5, 1, nullptr, &full);
  EXPECT_EQ(SavedBytes(resumed, dir / "a.pbac"), SavedBytes(full, dir / "b.pbac"));
  fs::remove_all(dir);

  // The diagnostics read the networks without changing them: without them, the same events
  // but theirs; they measured every evaluation (the probe from the second one on).
  EXPECT_NE(one.find("diagnostics 0 nan nan nan 0 0 0"), std::string::npos) << one.substr(0, 400);
  TrainerConfig off = tc;
  off.seed = 5;
  off.diagnostics = false;
  Trainer plain(task, off, *config);
  RecordingSink plain_sink;
  core::ThreadPool pool(1);
  plain.Run(pool, &plain_sink);
  std::string without;
  std::istringstream lines(one);
  for (std::string line; std::getline(lines, line);) {
    if (!line.starts_with("diagnostics ")) without += line + "\n";
  }
  EXPECT_EQ(plain_sink.text, without);
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryAlgorithm,
                         ::testing::ValuesIn(agents::AlgorithmNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

// ---- evaluation success and training.stop_when_solved ---------------------------------------

// A task whose success the test decides: one observation (the reset's draw u in [0, 1)),
// episodes of kEpisode steps, success at every step but the last, and at the last only when
// u < share. An evaluation's success rate (at the episodes' last steps) is then the share of
// its envs whose reset draw is below `share`, recomputable from the evaluation reset streams;
// "succeeded at some step" would be 1 every time. Reward success - 1, as Meta-World's.
class ScriptedSuccessTask : public vecenv::Task {
 public:
  static constexpr int kEpisode = 5;
  explicit ScriptedSuccessTask(double share)
      : Task({.id = "scripted-success", .reward_variant = "success - 1", .obs_dim = 1,
              .act_dim = 1, .timestep = 0.01, .max_episode_steps = kEpisode,
              .rewarded_above = -1.0, .has_success = true}),
        share_(share) {}
  std::unique_ptr<vecenv::EnvInstance> MakeInstance() const override {
    return std::make_unique<Instance>(share_);
  }
  int64_t InstanceBytes() const override { return sizeof(Instance); }

 private:
  class Instance : public vecenv::EnvInstance {
   public:
    explicit Instance(double share) : share_(share) {}
    void Reset(core::RngStream& rng, float* obs) noexcept override {
      state_ = {rng.Uniform(), 0};
      *obs = static_cast<float>(state_[0]);
    }
    vecenv::StepOutcome Step(const float* /*action*/, float* obs) noexcept override {
      ++state_[1];
      *obs = static_cast<float>(state_[0]);
      const bool success = state_[1] < kEpisode || state_[0] < share_;
      return {.reward = success ? 0.0 : -1.0, .success = success};
    }
    size_t state_bytes() const override { return sizeof(state_); }
    void SaveState(std::span<std::byte> out) const override {
      std::memcpy(out.data(), state_.data(), sizeof(state_));
    }
    bool LoadState(std::span<const std::byte> in, const core::StreamKey& /*reset_key*/) override {
      std::memcpy(state_.data(), in.data(), sizeof(state_));
      return true;
    }

   private:
    double share_;
    std::array<double, 2> state_ = {0, 0};  // u, episode step
  };
  double share_;
};

constexpr double kShare = 0.8;

TrainerConfig SolvedTestConfig(uint64_t seed, int stop_when_solved) {
  return {.total_timesteps = 2000, .warmup_steps = 50, .num_envs = 1, .updates_per_step = 0.05,
          .eval_frequency = 100, .eval_episodes = 3, .batch_size = 32, .buffer_size = 2000, .seed = seed,
          .stop_when_solved = stop_when_solved};
}

// Evaluation e's successes recomputed from its reset streams (VecEnv::ReseedResetStreams).
std::vector<uint8_t> ExpectedSuccesses(const TrainerConfig& c, uint64_t evaluation) {
  std::vector<uint8_t> out;
  for (int i = 0; i < c.eval_episodes; ++i) {
    core::RngStream rng(c.seed, core::StreamPurpose::kEvalEnvReset,
                        (evaluation << 32) | static_cast<uint64_t>(i));
    out.push_back(rng.Uniform() < kShare);
  }
  return out;
}

// The index of the evaluation after which stop_when_solved = n ends the run (the first with n
// evaluations in a row, itself the last, at success rate 1); -1 when none of `evals` is.
int ExpectedStop(const TrainerConfig& c, int evals, int n) {
  int streak = 0;
  for (int e = 0; e < evals; ++e) {
    const std::vector<uint8_t> s = ExpectedSuccesses(c, static_cast<uint64_t>(e));
    streak = std::all_of(s.begin(), s.end(), [](uint8_t x) { return x == 1; }) ? streak + 1 : 0;
    if (streak >= n) return e;
  }
  return -1;
}

// A seed whose evaluations make every case of the stop rule happen before stop_when_solved = 2
// stops: an evaluation at success rate 1 followed by one below it (no stop), and the stop not
// at the first evaluations. Found by recomputation, so the test's expectations are its own.
uint64_t InterestingSeed(int evals) {
  for (uint64_t seed = 1; seed < 200; ++seed) {
    const TrainerConfig c = SolvedTestConfig(seed, 2);
    const int stop = ExpectedStop(c, evals, 2);
    if (stop < 4 || ExpectedStop(c, evals, 1) >= stop - 1 || ExpectedStop(c, evals, 3) < 0) continue;
    return seed;
  }
  ADD_FAILURE() << "no seed below 200 fits";
  return 1;
}

TEST(EvaluationSuccess, IsEachEpisodesSuccessAtItsLastStep) {
  const auto task = std::make_shared<ScriptedSuccessTask>(kShare);
  const TrainerConfig c = SolvedTestConfig(3, 0);
  Trainer trainer(task, c, *SmallPbac());
  core::ThreadPool pool(2);
  const TrainResult result = trainer.Run(pool);
  ASSERT_EQ(result.evals.size(), 21u);  // 0, 100, ..., 2000
  EXPECT_FALSE(result.solved);
  int rates_of_one = 0, below_one = 0;
  for (size_t e = 0; e < result.evals.size(); ++e) {
    const EvalRecord& r = result.evals[e];
    const std::vector<uint8_t> expected = ExpectedSuccesses(c, e);
    ASSERT_TRUE(r.has_success());
    EXPECT_EQ(r.successes, expected) << e;
    const double share = static_cast<double>(std::count(expected.begin(), expected.end(), 1)) / 3.0;
    EXPECT_EQ(r.success_rate(), share) << e;
    for (size_t i = 0; i < r.returns.size(); ++i) {
      EXPECT_EQ(r.returns[i], expected[i] ? 0.0 : -1.0) << e << " " << i;  // success - 1, summed
      EXPECT_EQ(r.lengths[i], ScriptedSuccessTask::kEpisode);
    }
    rates_of_one += share == 1.0;
    below_one += share < 1.0;
  }
  EXPECT_GT(rates_of_one, 0);
  EXPECT_GT(below_one, 0);
  // The counting of the stop rule.
  std::vector<EvalRecord> evals(4, EvalRecord{0, {0, 0}, {1, 1}, {1, 1}});
  EXPECT_EQ(SolvedStreak(evals), 4);
  evals[1].successes = {1, 0};
  EXPECT_DOUBLE_EQ(evals[1].success_rate(), 0.5);
  EXPECT_EQ(SolvedStreak(evals), 2);
  evals[3].successes = {0, 1};
  EXPECT_EQ(SolvedStreak(evals), 0);
  evals[3].successes = {};  // no success record: never solved
  EXPECT_TRUE(std::isnan(evals[3].success_rate()));
  EXPECT_EQ(SolvedStreak(evals), 0);
  EXPECT_EQ(SolvedStreak({}), 0);
}

TEST(StopWhenSolved, EndsAfterTheNthConsecutiveSolvedEvaluationOnAnyThreadCount) {
  const auto task = std::make_shared<ScriptedSuccessTask>(kShare);
  const uint64_t seed = InterestingSeed(21);
  std::printf("seed %llu: stop_when_solved 1, 2, 3 stop after evaluations %d, %d, %d of 21\n",
              static_cast<unsigned long long>(seed), ExpectedStop(SolvedTestConfig(seed, 1), 21, 1),
              ExpectedStop(SolvedTestConfig(seed, 2), 21, 2), ExpectedStop(SolvedTestConfig(seed, 3), 21, 3));
  // Without the key: every evaluation, and the reference events.
  RecordingSink full;
  {
    Trainer trainer(task, SolvedTestConfig(seed, 0), *SmallPbac());
    core::ThreadPool pool(1);
    ASSERT_EQ(trainer.Run(pool, &full).evals.size(), 21u);
  }
  for (int n : {1, 2, 3}) {
    SCOPED_TRACE(n);
    const TrainerConfig c = SolvedTestConfig(seed, n);
    const int stop = ExpectedStop(c, 21, n);
    ASSERT_GE(stop, 0);
    std::string first;
    for (int threads : {1, 2}) {
      RecordingSink sink;
      Trainer trainer(task, c, *SmallPbac());
      core::ThreadPool pool(threads);
      const TrainResult r = trainer.Run(pool, &sink);
      EXPECT_FALSE(r.stopped);
      EXPECT_TRUE(r.solved);
      ASSERT_EQ(r.evals.size(), static_cast<size_t>(stop + 1));
      EXPECT_EQ(r.evals.back().global_step, stop * 100);
      EXPECT_EQ(r.env_steps, stop * 100);  // nothing after the solving evaluation
      EXPECT_EQ(trainer.global_step(), stop * 100);
      EXPECT_EQ(r.solved_step, (stop - n + 1) * 100);
      // The same events as the run without the key, up to the solving evaluation.
      const std::string eval_line = fmt::format("\neval {} ", stop * 100);
      const size_t at = full.text.find(eval_line);
      ASSERT_NE(at, std::string::npos);
      EXPECT_EQ(sink.text, full.text.substr(0, full.text.find('\n', at + 1) + 1));
      if (threads == 1) first = sink.text;
      EXPECT_EQ(sink.text, first) << "1 vs 2 threads";
    }
  }
}

TEST(StopWhenSolved, ASolvedRunResumedDoesNothingAndCheckpointsKeepTheSuccesses) {
  const fs::path dir = fs::temp_directory_path() / ("pbac_solved_ckpt_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto task = std::make_shared<ScriptedSuccessTask>(kShare);
  const TrainerConfig c = SolvedTestConfig(InterestingSeed(21), 2);
  core::ThreadPool pool(2);
  RecordingSink full_sink;
  StopAtPoll counter(0);
  Trainer full(task, c, *SmallPbac());
  const TrainResult full_result = full.Run(pool, &full_sink, nullptr, &counter);
  ASSERT_TRUE(full_result.solved);
  const std::string full_state = SavedBytes(full, dir / "full.pbac");

  // Resumed from the checkpoint written when it was solved: no event, no step, the same state.
  {
    Trainer resumed(task, c, *SmallPbac());
    resumed.LoadState(core::CheckpointReader::Open(dir / "full.pbac"));
    RecordingSink sink;
    const TrainResult r = resumed.Run(pool, &sink);
    EXPECT_TRUE(r.solved);
    EXPECT_EQ(r.solved_step, full_result.solved_step);
    EXPECT_EQ(r.env_steps, full_result.env_steps);
    EXPECT_EQ(sink.text, "");
    EXPECT_EQ(SavedBytes(resumed, dir / "again.pbac"), full_state);
  }
  // Stopped midway, saved, loaded: the same events and the same stop.
  for (int64_t stop : {counter.polls() / 3, counter.polls() - 2}) {
    SCOPED_TRACE(stop);
    RecordingSink sink;
    StopAtPoll control(stop);
    Trainer first(task, c, *SmallPbac());
    ASSERT_TRUE(first.Run(pool, &sink, nullptr, &control).stopped);
    SavedBytes(first, dir / "stopped.pbac");
    Trainer resumed(task, c, *SmallPbac());
    resumed.LoadState(core::CheckpointReader::Open(dir / "stopped.pbac"));
    const TrainResult r = resumed.Run(pool, &sink);
    EXPECT_TRUE(r.solved);
    EXPECT_EQ(sink.text, full_sink.text);
    EXPECT_EQ(SavedBytes(resumed, dir / "resumed.pbac"), full_state);
  }
  // A checkpoint of a task with has_success written before the successes were recorded (the
  // same sections without trainer.eval_success) is refused.
  {
    const core::CheckpointReader r = core::CheckpointReader::Open(dir / "full.pbac");
    ASSERT_TRUE(r.Has("trainer.eval_success"));
    core::CheckpointWriter w;
    std::vector<std::vector<std::byte>> kept;
    for (const auto& section : r.sections()) {
      if (section.name == "trainer.eval_success") continue;
      kept.push_back(r.ReadAll(section.name));
      w.AddCopy(section.name, kept.back());
    }
    w.Commit(dir / "old.pbac");
    Trainer old(task, c, *SmallPbac());
    try {
      old.LoadState(core::CheckpointReader::Open(dir / "old.pbac"));
      ADD_FAILURE() << "an old checkpoint without evaluation successes was loaded";
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kInputData);
      EXPECT_NE(std::string(e.what()).find("no evaluation successes"), std::string::npos) << e.what();
    }
  }
  fs::remove_all(dir);
}

TEST(StopWhenSolved, RefusesNegativeValuesAndTasksWithoutSuccess) {
  TrainerConfig c = SolvedTestConfig(1, -1);
  try {
    c.Validate();
    ADD_FAILURE() << "stop_when_solved = -1 accepted";
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
    EXPECT_STREQ(e.what(), "training.stop_when_solved = -1: expected an integer >= 0");
  }
  c.stop_when_solved = 2;
  try {
    Trainer trainer(vecenv::MakeTask("pendulum"), c, *SmallPbac());
    ADD_FAILURE() << "stop_when_solved on a task without success accepted";
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
    EXPECT_NE(std::string(e.what()).find("training.stop_when_solved = 2: task pendulum reports no "
                                         "success"), std::string::npos) << e.what();
  }
  c.stop_when_solved = 0;
  Trainer plain(vecenv::MakeTask("pendulum"), c, *SmallPbac());  // off: any task
  EXPECT_EQ(plain.global_step(), 0);
}

// The run folder of a task with has_success: eval.csv's success column, eval/success_rate in
// metrics.jsonl, and a solved run's summary.
TEST_F(TrainRunTest, RunFolderRecordsSuccessesAndTheSolvedStop) {
  const auto task = std::make_shared<ScriptedSuccessTask>(kShare);
  const TrainerConfig c = SolvedTestConfig(InterestingSeed(21), 2);
  Trainer trainer(task, c, *SmallPbac());
  run::RunInfo info{"scripted-success", "pbac", c.seed, {{"seed", c.seed}}, {{"threads", 1}}};
  info.success = true;
  run::RunWriter writer(root_, info, /*log_every_updates=*/0);
  core::ThreadPool pool(1);
  const TrainResult result = trainer.Run(pool, &writer);
  ASSERT_TRUE(result.solved);
  writer.Finish(result);
  std::ifstream eval(writer.dir() / "eval.csv");
  std::string line;
  std::getline(eval, line);
  EXPECT_EQ(line, "step,episode,return,length,success");
  size_t row = 0;
  while (std::getline(eval, line)) {
    const EvalRecord& e = result.evals[row / 3];
    const size_t i = row % 3;
    EXPECT_EQ(line, fmt::format("{},{},{},{},{}", e.global_step, i, e.returns[i], e.lengths[i],
                                static_cast<int>(e.successes[i])));
    ++row;
  }
  EXPECT_EQ(row, 3 * result.evals.size());
  std::ifstream metrics(writer.dir() / "metrics.jsonl");
  std::getline(metrics, line);
  const auto tags = nlohmann::json::parse(line)["schema"]["tags"];
  EXPECT_NE(std::find(tags.begin(), tags.end(), "eval/success_rate"), tags.end());
  size_t evals = 0;
  while (std::getline(metrics, line)) {
    const auto j = nlohmann::json::parse(line);
    if (!j.contains("eval/mean_return")) continue;
    ASSERT_LT(evals, result.evals.size());
    EXPECT_EQ(j["eval/success_rate"].get<double>(), result.evals[evals].success_rate());
    ++evals;
  }
  EXPECT_EQ(evals, result.evals.size());
  const auto summary = nlohmann::json::parse(ReadFile(writer.dir() / "summary.json"));
  EXPECT_EQ(summary["stopped"], "solved");
  EXPECT_EQ(summary["solved_step"], result.solved_step);
  EXPECT_EQ(summary["env_steps"], result.env_steps);
  EXPECT_EQ(summary["final_success_rate"], 1.0);
}

TEST(JsonNumber, NonFiniteValuesStayVisible) {
  EXPECT_EQ(run::JsonNumber(std::nan("")), "nan");
  EXPECT_EQ(run::JsonNumber(INFINITY), "inf");
  EXPECT_EQ(run::JsonNumber(-INFINITY), "-inf");
  EXPECT_EQ(run::JsonNumber(1.5), 1.5);
}

}  // namespace
}  // namespace pbac::train
