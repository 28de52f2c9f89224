// PBAC learns: a small fixed-seed PBAC on cartpole-swingup ends far above a random policy.
// Budget: 12,000 env steps (2,000 warm-up), 10,000 updates of K = 5 critics and heads,
// width 64, batch 128 — about 15 s on 2 cores. Random actions score about 4 here.
#include <gtest/gtest.h>

#include "agents/pbac.h"
#include "agents/registry.h"
#include "agents/train/trainer.h"
#include "vecenv/registry.h"

namespace pbac::train {
namespace {

TEST(Learning, SmallPbacSwingsUpTheCartpole) {
  auto task = vecenv::MakeTask("cartpole-swingup");
  const TrainerConfig tc{.total_timesteps = 12000, .warmup_steps = 2000, .num_envs = 1,
                         .updates_per_step = 1.0, .eval_frequency = 12000, .eval_episodes = 4,
                         .buffer_size = 100000, .seed = 1};
  agents::PbacConfig pc;
  pc.num_critics = 5;
  pc.batch_size = 128;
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

}  // namespace
}  // namespace pbac::train

namespace pbac::train {
namespace {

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
