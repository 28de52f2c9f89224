// The exploration diagnostics: the coverage projection of every task, VecEnv's projection of
// the state a step reached, the spread of the ensembles against direct computations, and the
// counters, cells and checkpoint round trip of train::ExplorationDiagnostics.
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "agents/critic_ensemble.h"
#include "agents/ensemble_spread.h"
#include "agents/multi_head_actor.h"
#include "agents/registry.h"
#include "agents/train/exploration_diagnostics.h"
#include "core/checkpoint_file.h"
#include "core/rng.h"
#include "core/settings.h"
#include "vecenv/registry.h"
#include "vecenv/vec_env.h"

namespace pbac::train {
namespace {

namespace fs = std::filesystem;

std::unique_ptr<agents::Agent> SmallAgent(const std::string& algorithm, int obs_dim, int act_dim,
                                          int batch) {
  std::unique_ptr<agents::AgentConfig> config = agents::MakeAgentConfig(algorithm);
  core::Settings settings;
  config->Register(settings);
  std::vector<std::string> flags;
  for (const std::string& key : settings.Keys()) {
    if (key.ends_with("_hidden_dim")) flags.push_back("--" + key + "=16");
  }
  settings.ApplyFlags(flags);
  config->Validate();
  return config->Make({.obs_dim = obs_dim, .act_dim = act_dim, .batch_size = batch, .seed = 3});
}

std::vector<float> RandomRows(int rows, int cols, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 0);
  std::vector<float> v(static_cast<size_t>(rows) * cols);
  for (float& x : v) x = static_cast<float>(rng.Uniform(-1, 1));
  return v;
}

// Every task has a projection; right after a reset it reads the documented start state.
TEST(CoverageProjection, EveryTaskProjectsItsResetState) {
  for (const std::string& id : vecenv::TaskIds()) {
    SCOPED_TRACE(id);
    auto task = vecenv::MakeTask(id);
    const vecenv::CoverageProjection& c = task->spec().coverage;
    ASSERT_TRUE(c.defined());
    EXPECT_FALSE(c.y.label.empty());
    EXPECT_LT(c.x.min, c.x.max);
    EXPECT_LT(c.y.min, c.y.max);
    auto env = task->MakeInstance();
    core::RngStream rng(1, core::StreamPurpose::kTest, 0);
    std::vector<float> obs(task->spec().obs_dim);
    env->Reset(rng, obs.data());
    float xy[2] = {NAN, NAN};
    ASSERT_TRUE(env->Project(xy));
    EXPECT_TRUE(std::isfinite(xy[0]) && std::isfinite(xy[1]));
    if (id.starts_with("hopper") || id.starts_with("walker2d")) {
      EXPECT_NEAR(xy[0], 0.0, 0.01);   // rootx
      EXPECT_NEAR(xy[1], 1.25, 0.01);  // rootz: the torso starts 1.25 m up
    } else if (id.starts_with("cartpole")) {
      EXPECT_NEAR(xy[0], obs[0], 1e-6);                         // the cart position
      EXPECT_NEAR(std::abs(xy[1]), std::numbers::pi, 0.05);      // the pole hangs down
      EXPECT_NEAR(std::cos(xy[1]), obs[1], 1e-5);                // obs[1] = cos of the angle
    } else if (id.starts_with("reacher")) {
      EXPECT_LE(std::hypot(xy[0], xy[1]), 0.25);  // arm + hand, 0.12 m each, plus the finger
    } else if (id.starts_with("ball_in_cup")) {
      EXPECT_NEAR(xy[0], obs[2], 1e-6);  // the ball's x joint is its world x
      EXPECT_GE(xy[1], 0.4 - 1e-6);      // reset draws the ball's world z in [0.4, 0.7]
      EXPECT_LE(xy[1], 0.7 + 1e-6);
    } else if (id.starts_with("metaworld")) {
      EXPECT_EQ(xy[0], obs[0]);  // the hand's x and y, the observation's first values
      EXPECT_EQ(xy[1], obs[1]);
      // The reset brings the hand to (0, 0.6, 0.2), or (0, 0.4, 0.2) for the window tasks.
      EXPECT_NEAR(xy[0], 0.0, 0.01);
      EXPECT_NEAR(xy[1], id.starts_with("metaworld-window") ? 0.4 : 0.6, 0.01);
    } else if (id == "pendulum") {
      EXPECT_NEAR(std::cos(xy[0]), obs[0], 1e-6);
      EXPECT_NEAR(std::sin(xy[0]), obs[1], 1e-6);
      EXPECT_EQ(xy[1], obs[2]);
    }
  }
}

// The projection VecEnv writes is of the state the step reached, before the autoreset: at the
// truncation step it matches final_obs, not the new episode's first observation.
TEST(CoverageProjection, VecEnvProjectsTheStateBeforeTheAutoreset) {
  auto task = vecenv::MakeTask("pendulum");
  vecenv::VecEnv envs(task, {.num_envs = 3, .seed = 4});
  vecenv::StepBuffers buffers(envs);
  std::vector<float> projection(6, 0.0f), actions(3, 0.5f);
  core::ThreadPool pool(2);
  envs.Reset(pool, buffers.obs_view());
  vecenv::StepOutput out = buffers.view();
  out.projection = projection.data();
  for (int t = 1; t <= task->spec().max_episode_steps; ++t) {
    envs.Step(pool, {actions.data(), 3, 1}, out);
    for (int i = 0; i < 3; ++i) {
      const float* last = &buffers.final_obs[3 * i];
      EXPECT_NEAR(std::cos(projection[2 * i]), last[0], 1e-5) << t;
      EXPECT_NEAR(std::sin(projection[2 * i]), last[1], 1e-5) << t;
      EXPECT_EQ(projection[2 * i + 1], last[2]) << t;
    }
  }
  ASSERT_TRUE(buffers.truncated[0]);
  EXPECT_NE(buffers.obs[2], buffers.final_obs[2]);  // a new episode began: its first obs differs
}

// Sample standard deviation across members, averaged over rows, computed directly.
double MeanSampleStd(const std::vector<std::vector<double>>& members) {
  const size_t k = members.size(), rows = members[0].size();
  double total = 0;
  for (size_t b = 0; b < rows; ++b) {
    double mean = 0, sq = 0;
    for (size_t m = 0; m < k; ++m) mean += members[m][b] / static_cast<double>(k);
    for (size_t m = 0; m < k; ++m) sq += (members[m][b] - mean) * (members[m][b] - mean);
    total += std::sqrt(sq / static_cast<double>(k - 1));
  }
  return total / static_cast<double>(rows);
}

TEST(EnsembleSpread, MatchesTheMembersOutputs) {
  constexpr int kObs = 4, kAct = 2, kRows = 8;
  const std::vector<float> obs = RandomRows(kRows, kObs, 1), act = RandomRows(kRows, kAct, 2);
  core::ThreadPool pool(2);
  for (const std::string& algorithm : agents::AlgorithmNames()) {
    SCOPED_TRACE(algorithm);
    std::unique_ptr<agents::Agent> agent = SmallAgent(algorithm, kObs, kAct, kRows);
    const agents::EnsembleSpread spread =
        agents::MeasureSpread(pool, *agent, {obs.data(), kRows, kObs}, {act.data(), kRows, kAct});
    // The critics' outputs, member by member (output 0 of each).
    agents::CriticEnsemble& critics = agent->critics();
    const int k = critics.num_critics(), outs = critics.mlp().shape().out_dim;
    std::vector<float> q(static_cast<size_t>(k) * kRows * outs);
    critics.ForwardForLoss(pool, {obs.data(), kRows, kObs}, {act.data(), kRows, kAct}, q.data());
    std::vector<std::vector<double>> members(k, std::vector<double>(kRows));
    for (int m = 0; m < k; ++m) {
      for (int b = 0; b < kRows; ++b) members[m][b] = q[(size_t(m) * kRows + b) * outs];
    }
    if (k == 2) {  // the two-critic case in closed form: |q1 − q2| / √2
      double expected = 0;
      for (int b = 0; b < kRows; ++b) {
        expected += std::abs(members[0][b] - members[1][b]) / std::sqrt(2.0) / kRows;
      }
      EXPECT_NEAR(spread.critic_std, expected, 1e-6 * (1 + expected));
    }
    EXPECT_NEAR(spread.critic_std, MeanSampleStd(members), 1e-6 * (1 + spread.critic_std));
    EXPECT_GT(spread.critic_std, 0.0);  // independently initialised members disagree

    agents::MultiHeadActor& actor = agent->actor();
    const int m_count = actor.num_members(), h_count = actor.num_heads();
    if (m_count * h_count < 2) {
      EXPECT_TRUE(std::isnan(spread.head_std));
      continue;
    }
    std::vector<float> a(static_cast<size_t>(m_count) * kRows * h_count * kAct);
    actor.Forward(pool, {obs.data(), kRows, kObs});
    actor.HeadMeans(a.data());
    double head_total = 0;
    for (int j = 0; j < kAct; ++j) {
      std::vector<std::vector<double>> heads;
      for (int m = 0; m < m_count; ++m) {
        for (int h = 0; h < h_count; ++h) {
          std::vector<double> column(kRows);
          for (int b = 0; b < kRows; ++b) {
            column[b] = a[((size_t(m) * kRows + b) * h_count + h) * kAct + j];  // [M x B x H x A]
          }
          heads.push_back(column);
        }
      }
      head_total += MeanSampleStd(heads) / kAct;
    }
    EXPECT_NEAR(spread.head_std, head_total, 1e-6 * (1 + head_total));
    EXPECT_GT(spread.head_std, 0.0);
  }
}

// A pendulum-shaped run of two envs, stepped by hand: the cells, the edge clamp, a fault's NaN,
// the rewarded episodes, the probe, and the checkpoint round trip.
// Meta-World's success - 1: a step of reward 0 is a success, so an episode with one is rewarded;
// an episode of -1 throughout is not.
TEST(ExplorationDiagnostics, SuccessMinusOneRewardsCountSuccessEpisodes) {
  const vecenv::TaskSpec spec = vecenv::MakeTask("metaworld-reach")->spec();
  EXPECT_EQ(spec.rewarded_above, -1.0);
  ExplorationDiagnostics d(spec, 2, 4);
  const std::vector<uint8_t> no(2, 0), both(2, 1);
  d.OnStep(std::vector<float>{-1, -1}, no, no);
  d.OnStep(std::vector<float>{0, -1}, no, no);  // env 0 succeeds once
  d.OnStep(std::vector<float>{-1, -1}, no, both);
  agents::ReplayBuffer replay({.capacity = 4, .obs_dim = spec.obs_dim, .act_dim = spec.act_dim});
  std::unique_ptr<agents::Agent> agent = SmallAgent("sac", spec.obs_dim, spec.act_dim, 4);
  core::ThreadPool pool(1);
  const DiagnosticsRecord r = d.Measure(pool, 3, *agent, replay, nullptr);
  EXPECT_EQ(r.episodes, 2);
  EXPECT_EQ(r.rewarded_episodes, 1);
}

TEST(ExplorationDiagnostics, CountsCellsEpisodesAndRoundTrips) {
  vecenv::TaskSpec spec = vecenv::MakeTask("pendulum")->spec();
  spec.coverage.x.min = 0.0;
  spec.coverage.x.max = 1.0;
  spec.coverage.y.min = -1.0;
  spec.coverage.y.max = 1.0;
  constexpr int kBatch = 4;
  ExplorationDiagnostics d(spec, 2, kBatch);
  float* xy = d.projection_buffer();
  ASSERT_NE(xy, nullptr);
  const auto step = [&](std::vector<float> p, std::vector<float> reward,
                        std::vector<uint8_t> ended) {
    std::copy(p.begin(), p.end(), xy);
    const std::vector<uint8_t> no(2, 0);
    d.OnStep(reward, ended, no);
  };
  step({0.01f, -0.99f, 0.5f, 0.0f}, {0, 0}, {0, 0});    // cells (0, 0) and (25, 25)
  step({0.011f, -0.98f, 7.0f, -5.0f}, {0, 0.5f}, {0, 0});  // (0, 0) again; (49, 0): clamped
  step({NAN, NAN, 0.999f, 0.999f}, {1, 0}, {1, 1});      // env 0 faulted; (49, 49); both end
  step({0.5f, 0.0f, 0.5f, 0.0f}, {0, 0}, {0, 1});        // (25, 25) twice; env 1 ends unpaid

  agents::ReplayBuffer replay({.capacity = 16, .obs_dim = 3, .act_dim = 1});
  std::unique_ptr<agents::Agent> agent = SmallAgent("pbac", 3, 1, kBatch);
  core::ThreadPool pool(1);
  const DiagnosticsRecord early = d.Measure(pool, 8, *agent, replay, nullptr);
  EXPECT_EQ(early.global_step, 8);
  EXPECT_TRUE(std::isnan(early.critic_std_probe) && std::isnan(early.head_std_probe) &&
              std::isnan(early.critic_std_batch));  // no probe yet, no update yet
  EXPECT_EQ(early.episodes, 3);
  EXPECT_EQ(early.rewarded_episodes, 2);  // env 0 (paid at step 3) and env 1 (at step 2)
  EXPECT_DOUBLE_EQ(early.rewarded_episode_share(), 2.0 / 3.0);
  ASSERT_TRUE(early.has_coverage);
  ASSERT_EQ(early.coverage_cells, 4);
  const std::vector<CoverageCell> expected = {{0, 0, 2}, {49, 0, 1}, {25, 25, 3}, {49, 49, 1}};
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(early.cells[i].x, expected[i].x) << i;
    EXPECT_EQ(early.cells[i].y, expected[i].y) << i;
    EXPECT_EQ(early.cells[i].visits, expected[i].visits) << i;
  }

  // The probe: the replay's first kBatch rows, copied once they exist.
  const std::vector<float> obs = RandomRows(6, 3, 5), act = RandomRows(6, 1, 6), zero(6, 0.0f);
  const std::vector<uint8_t> flags(6, 0);
  replay.Add({obs.data(), 6, 3}, {act.data(), 6, 1}, zero, {obs.data(), 6, 3}, flags, flags);
  agents::SampledBatch batch(kBatch, replay.config());
  core::RngStream sample(1, core::StreamPurpose::kTest, 1);
  replay.Sample(kBatch, sample, batch);
  const DiagnosticsRecord later = d.Measure(pool, 9, *agent, replay, &batch);
  const agents::EnsembleSpread probe =
      agents::MeasureSpread(pool, *agent, {obs.data(), kBatch, 3}, {act.data(), kBatch, 1});
  EXPECT_EQ(later.critic_std_probe, probe.critic_std);
  EXPECT_EQ(later.head_std_probe, probe.head_std);
  EXPECT_EQ(later.critic_std_batch,
            agents::MeasureSpread(pool, *agent, batch.obs_view(), batch.action_view()).critic_std);

  // Round trip: a loaded copy measures the same, and keeps counting from there.
  const fs::path path = fs::temp_directory_path() / ("pbac_diagnostics_" + std::to_string(getpid()));
  core::CheckpointWriter w;
  d.SaveState(w, "diagnostics");
  w.Commit(path);
  ExplorationDiagnostics loaded(spec, 2, kBatch);
  loaded.LoadState(core::CheckpointReader::Open(path), "diagnostics");
  fs::remove(path);
  std::copy_n(std::vector<float>{0.01f, -0.99f, 0.01f, -0.99f}.begin(), 4, loaded.projection_buffer());
  std::copy_n(std::vector<float>{0.01f, -0.99f, 0.01f, -0.99f}.begin(), 4, xy);
  const std::vector<uint8_t> no(2, 0);
  const std::vector<float> nothing(2, 0.0f);
  d.OnStep(nothing, no, no);
  loaded.OnStep(nothing, no, no);
  const DiagnosticsRecord a = d.Measure(pool, 10, *agent, replay, &batch);
  const DiagnosticsRecord b = loaded.Measure(pool, 10, *agent, replay, &batch);
  EXPECT_EQ(a.critic_std_probe, b.critic_std_probe);
  EXPECT_EQ(a.episodes, b.episodes);
  EXPECT_EQ(a.rewarded_episodes, b.rewarded_episodes);
  ASSERT_EQ(a.cells.size(), b.cells.size());
  EXPECT_EQ(b.cells[0].visits, 4);  // (0, 0): two before, two now
  // A checkpoint whose counts cannot be this run's is refused.
  ExplorationDiagnostics other(spec, 2, kBatch + 1);
  core::CheckpointWriter w2;
  d.SaveState(w2, "diagnostics");
  w2.Commit(path);
  EXPECT_THROW(other.LoadState(core::CheckpointReader::Open(path), "diagnostics"), core::Error);
  fs::remove(path);
}

}  // namespace
}  // namespace pbac::train
