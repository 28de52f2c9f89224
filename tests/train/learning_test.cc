// The agents learn. Default run: a small fixed-seed PBAC on cartpole-swingup ends far above a
// random policy (12,000 env steps, 2,000 warm-up, 10,000 updates of K = 5 critics and heads,
// width 64, batch 128 — about 15 s on 2 cores; random actions score about 4 here), and a small
// SAC swings the pendulum up. Opt-in (label learning-long): PBAC at the paper settings on
// cartpole-swingup, and every baseline at its default settings on pendulum.
#include <gtest/gtest.h>

#include "agents/pbac.h"
#include "agents/registry.h"
#include <map>
#include <string>
#include <vector>

#include "agents/train/trainer.h"
#include "core/settings.h"
#include "vecenv/registry.h"

namespace pbac::train {
namespace {

TEST(Learning, SmallPbacSwingsUpTheCartpole) {
  auto task = vecenv::MakeTask("cartpole-swingup");
  const TrainerConfig tc{.total_timesteps = 12000, .warmup_steps = 2000, .num_envs = 1,
                         .updates_per_step = 1.0, .eval_frequency = 12000, .eval_episodes = 4,
                         .batch_size = 128, .buffer_size = 100000, .seed = 1};
  agents::PbacConfig pc;
  pc.num_critics = 5;
  pc.actor_network.hidden_dim = 64;
  pc.critic_network.hidden_dim = 64;
  Trainer trainer(task, tc, agents::AgentConfigOf<agents::PbacConfig, agents::Pbac>("pbac", pc));
  core::ThreadPool pool(2);
  const TrainResult result = trainer.Run(pool);
  ASSERT_EQ(result.evals.size(), 2u);
  const double before = result.evals.front().mean_return();
  const double after = result.evals.back().mean_return();
  std::printf("eval return: %.1f before training, %.1f after 12k steps\n", before, after);
  EXPECT_LT(before, 50.0);
  EXPECT_GT(after, 150.0);
}

// `algorithm` at its defaults with `flags` (its model.* keys) applied.
std::unique_ptr<agents::AgentConfig> Configured(const std::string& algorithm,
                                                const std::vector<std::string>& flags) {
  std::unique_ptr<agents::AgentConfig> config = agents::MakeAgentConfig(algorithm);
  core::Settings settings;
  config->Register(settings);
  settings.ApplyFlags(flags);
  config->Validate();
  return config;
}

// Mean evaluation return at each evaluation, printed as the curve.
std::vector<double> Curve(const TrainResult& result, const std::string& what) {
  std::vector<double> curve;
  for (const EvalRecord& e : result.evals) {
    curve.push_back(e.mean_return());
    std::printf("%s: step %lld: eval return %.1f\n", what.c_str(),
                static_cast<long long>(e.global_step), e.mean_return());
  }
  return curve;
}

// SAC (ObjectRL's, relu) in the small-network regime: 3 Linear layers of width 64, batch 100,
// on pendulum, seed 1: 10,000 env steps with 1,000 warm-up = 9,000 updates, 10 evaluation
// episodes every 2,000 steps; about 4 s on one core. Seen: -1409 at 0, -272 at 8k, -197 at 10k.
// Random actions score about -1400 (-1200 .. -1700); the task is solved near -150.
TEST(Learning, SmallSacSwingsUpThePendulum) {
  auto task = vecenv::MakeTask("pendulum");
  const TrainerConfig tc{.total_timesteps = 10000, .warmup_steps = 1000, .num_envs = 1,
                         .updates_per_step = 1.0, .eval_frequency = 2000, .eval_episodes = 10,
                         .batch_size = 100, .buffer_size = 100000, .seed = 1};
  Trainer trainer(task, tc,
                  *Configured("sac", {"--model.actor_hidden_dim=64", "--model.critic_hidden_dim=64"}));
  core::ThreadPool pool(2);
  const std::vector<double> curve = Curve(trainer.Run(pool), "sac");
  ASSERT_EQ(curve.size(), 6u);
  EXPECT_LT(curve.front(), -1000.0);
  EXPECT_GT(curve.back(), -400.0);
}

}  // namespace
}  // namespace pbac::train

namespace pbac::train {
namespace {

// Opt-in: every baseline at its default model settings (networks, K, learning rates, REDQ's 20
// updates per step, ...) on pendulum, seed 1, 2 threads: 1,000 warm-up steps, then 9,000 env
// steps (REDQ: 3,000, since it makes 20 updates per step), 10 evaluation episodes every 2,000
// steps. The bound is the last evaluation's. Seen (2 threads on the 2-core machine, 47 min in
// all, part of it beside a CI build), evaluation return at 0 / 4k / the end, and minutes:
//   sac -1210 / -233 / -168 (2.6)   td3 -1287 / -973 / -156 (2.4)   redq -1210 / -178 at 4k (15)
//   drnd -1210 / -259 / -168 (3.8)  bootdqnp -1361 / -178 / -156 (16.5)
//   ben -1069 / -288 / -163 (3.6)   sunrise -1162 / -1121 / -170 (3.2)
struct PendulumCase {
  const char* algorithm;
  int64_t steps;
  double final_above;
};
class PendulumLearning : public ::testing::TestWithParam<PendulumCase> {};

TEST_P(PendulumLearning, DefaultSettingsSwingUp) {
  const PendulumCase& c = GetParam();
  auto task = vecenv::MakeTask("pendulum");
  const std::unique_ptr<agents::AgentConfig> config = agents::MakeAgentConfig(c.algorithm);
  const TrainerConfig tc{.total_timesteps = c.steps, .warmup_steps = 1000, .num_envs = 1,
                         .updates_per_step = config->training_defaults().updates_per_step,
                         .eval_frequency = 2000, .eval_episodes = 10, .buffer_size = 1000000,
                         .seed = 1};
  Trainer trainer(task, tc, *config);
  core::ThreadPool pool(2);
  const std::vector<double> curve = Curve(trainer.Run(pool), c.algorithm);
  EXPECT_GT(curve.back(), c.final_above);
}

INSTANTIATE_TEST_SUITE_P(
    LearningLong, PendulumLearning,
    ::testing::Values(PendulumCase{"sac", 10000, -400}, PendulumCase{"td3", 10000, -400},
                      PendulumCase{"redq", 4000, -400}, PendulumCase{"drnd", 10000, -400},
                      PendulumCase{"bootdqnp", 10000, -400}, PendulumCase{"ben", 10000, -400},
                      PendulumCase{"sunrise", 10000, -400}),
    [](const ::testing::TestParamInfo<PendulumCase>& p) { return std::string(p.param.algorithm); });

// Opt-in (ctest label learning-long, `make learn-check`): PBAC at the paper settings (K = 10,
// crelu + LayerNorm 3 x 256, batch 256, 10,000 warm-up steps, κ = 0.05, PSR 5, learned α) on
// cartpole-swingup, seed 1, 40,000 env steps = 30,000 updates. Seen (2 threads, ~20 min on the
// 2-core machine): eval return 24.9 at 0, 181.1 at 20k, 373.1 at 30k, 437.1 at 40k.
TEST(LearningLong, PaperPbacOnCartpoleSwingup) {
  auto task = vecenv::MakeTask("cartpole-swingup");
  const TrainerConfig tc{.total_timesteps = 40000, .warmup_steps = 10000, .num_envs = 1,
                         .updates_per_step = 1.0, .eval_frequency = 10000, .eval_episodes = 10,
                         .buffer_size = 1000000, .seed = 1};
  Trainer trainer(task, tc, *agents::MakeAgentConfig("pbac"));
  core::ThreadPool pool(2);
  const TrainResult result = trainer.Run(pool);
  for (const EvalRecord& e : result.evals) {
    std::printf("step %lld: eval return %.1f\n", static_cast<long long>(e.global_step),
                e.mean_return());
  }
  EXPECT_GT(result.evals.back().mean_return(), 350.0);
}

}  // namespace
}  // namespace pbac::train
