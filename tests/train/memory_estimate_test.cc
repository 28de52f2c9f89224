// The memory estimate a run is checked against before it allocates (Agent::BytesNeeded,
// train::EstimateTrainerMemory) against what constructing the agent and the trainer really
// allocates, measured with glibc's mallinfo2 (every arena and mmapped block), for every
// algorithm at several sizes; and the refusal of a run too big for the machine.
#include <malloc.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "agents/registry.h"
#include "agents/replay_buffer.h"
#include "run/run_config.h"
#include "agents/train/trainer.h"
#include "core/error.h"
#include "core/settings.h"
#include "vecenv/registry.h"

namespace pbac::train {
namespace {

int64_t HeapInUse() {
  const struct mallinfo2 info = mallinfo2();
  return static_cast<int64_t>(info.uordblks + info.hblkhd);
}

run::RunConfig Configure(const std::vector<std::string>& flags) {
  run::RunConfig run;
  core::Settings settings;
  run::LoadRunSettings(settings, run, "", flags);
  run.Validate();
  return run;
}

struct Case {
  std::string algorithm, env;
  int hidden, batch, envs, eval_episodes;
};

std::string Name(const Case& c) {
  return fmt::format("{} on {}, width {}, batch {}, {} envs, {} eval", c.algorithm, c.env,
                     c.hidden, c.batch, c.envs, c.eval_episodes);
}

std::vector<Case> Cases() {
  std::vector<Case> cases;
  for (const std::string& algorithm : agents::AlgorithmNames()) {
    cases.push_back({algorithm, "hopper", 256, 256, 1, 10});
    cases.push_back({algorithm, "humanoid", 512, 1024, 16, 4});
    cases.push_back({algorithm, "reacher-easy", 64, 4096, 64, 64});
  }
  return cases;
}

// The estimate must not fall short of what is allocated (by more than the small allocations
// it leaves out), nor exceed it by more than 15 % (measured: 0.2 to 7 % over, the scratch bound).
void ExpectClose(int64_t estimate, int64_t measured, const std::string& what) {
  constexpr int64_t kSlack = 1 << 20;  // 1 MiB of small objects
  EXPECT_GE(estimate + kSlack, measured) << what << ": estimate " << estimate << " < measured " << measured;
  EXPECT_LE(estimate, measured + measured * 15 / 100 + kSlack)
      << what << ": estimate " << estimate << " > 1.15 x measured " << measured;
}

TEST(MemoryEstimate, AgentEstimateMatchesWhatMakeAllocates) {
  for (const Case& c : Cases()) {
    const run::RunConfig run = Configure({"--model.name", c.algorithm,
                                     "--model.actor_hidden_dim", std::to_string(c.hidden),
                                     "--model.critic_hidden_dim", std::to_string(c.hidden),
                                     "--training.batch_size", std::to_string(c.batch)});
    const auto task = vecenv::MakeTask(c.env, {});
    const agents::AgentDims dims{.obs_dim = task->spec().obs_dim, .act_dim = task->spec().act_dim,
                                 .num_envs = c.envs, .max_eval_batch = c.eval_episodes,
                                 .batch_size = run.trainer.batch_size, .seed = 1};
    const int64_t estimate = run.model->BytesNeeded(dims);
    const int64_t before = HeapInUse();
    std::unique_ptr<agents::Agent> agent = run.model->Make(dims);
    const int64_t measured = HeapInUse() - before;
    ExpectClose(estimate, measured, Name(c));
  }
}

TEST(MemoryEstimate, TrainerEstimateMatchesWhatTheTrainerAllocates) {
  for (const Case& c : Cases()) {
    const run::RunConfig run = Configure({"--model.name", c.algorithm, "--env.name", c.env,
                                     "--model.actor_hidden_dim", std::to_string(c.hidden),
                                     "--model.critic_hidden_dim", std::to_string(c.hidden),
                                     "--training.batch_size", std::to_string(c.batch),
                                     "--env.num_envs", std::to_string(c.envs),
                                     "--training.eval_episodes", std::to_string(c.eval_episodes),
                                     "--training.buffer_size", "20000"});
    const auto task = vecenv::MakeTask(run.env_name, run.task_options);
    const TrainerMemory estimate = EstimateTrainerMemory(*task, run.trainer, *run.model);
    const int64_t before = HeapInUse();
    auto trainer = std::make_unique<Trainer>(task, run.trainer, *run.model);
    const int64_t measured = HeapInUse() - before;
    ExpectClose(estimate.total(), measured, Name(c));
    EXPECT_GT(estimate.agent, 0);
    EXPECT_GT(estimate.envs, 0);
    EXPECT_GE(estimate.replay, agents::ReplayBuffer::BytesNeeded({.capacity = 20000,
                                                                  .obs_dim = task->spec().obs_dim,
                                                                  .act_dim = task->spec().act_dim}));
  }
}

TEST(MemoryEstimate, RunTooBigForTheMachineIsRefusedBeforeAllocating) {
  const int64_t machine = agents::MachineMemory().bytes;
  ASSERT_GT(machine, 0);
  // 100 critics of width 8192 (3 layers, CReLU): about 100 x 2 x 8192^2 x 5 floats x 4 bytes.
  const run::RunConfig run = Configure({"--model.num_critics", "100", "--model.critic_hidden_dim", "8192"});
  const auto task = vecenv::MakeTask("hopper", {});
  const TrainerMemory estimate = EstimateTrainerMemory(*task, run.trainer, *run.model);
  ASSERT_GT(estimate.total(), machine) << "this machine has more than " << estimate.total() << " bytes";
  const int64_t before = HeapInUse();
  try {
    Trainer trainer(task, run.trainer, *run.model);
    FAIL() << "a run of " << estimate.total() << " bytes was not refused";
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
    const std::string message = e.what();
    EXPECT_NE(message.find("GiB, more than the"), std::string::npos) << message;
    EXPECT_NE(message.find("model.num_critics"), std::string::npos) << message;
    EXPECT_NE(message.find(fmt::format("{:.1f} GiB for the pbac networks",
                                       static_cast<double>(estimate.agent) / (1 << 30))),
              std::string::npos)
        << message;
  }
  EXPECT_LT(HeapInUse() - before, 1 << 20) << "memory was allocated before the refusal";
}

}  // namespace
}  // namespace pbac::train
