// VecEnv: N envs of one task, stepped in parallel on the pool into caller-owned SoA buffers.
//
//   auto task = vecenv::MakeTask("hopper");
//   vecenv::VecEnv envs(task, {.num_envs = 16, .seed = 1});
//   vecenv::StepBuffers buf(envs);
//   envs.Reset(pool, buf.obs_view());
//   while (...) {
//     Policy(buf.obs, actions);                    // num_envs x act_dim, in [-1, 1]
//     envs.Step(pool, {actions.data(), 16, 3}, buf.view());
//     replay.Add(obs_before, actions, buf.reward, buf.final_obs, buf.terminated, buf.truncated);
//   }
//
// Step semantics (autoreset in the same call):
// - final_obs row i is the observation this step reached in env i: the true last observation
//   when the episode ended, else the same as obs row i. Store it as the transition's next obs.
// - obs row i is what env i's policy acts on next: the first observation of a new episode when
//   the episode ended in this step (the env was reset in the same call), else final_obs row i.
// - terminated: the task's MDP ended (unhealthy); only this stops bootstrapping.
//   truncated: the time limit (max_episode_steps) was reached, or a physics fault happened. Both
//   can be set together on the last step, as with Gymnasium's TimeLimit.
// - success (optional, StepOutput::success): like final_obs, of the state the step reached.
// - physics_reset: MuJoCo silently reset the state (bad qpos/qvel/qacc), the model's contact or
//   constraint capacity overflowed, or the observation or reward came out non-finite. That step has reward 0, truncated = 1, final_obs = the last valid
//   observation (the one the action was chosen from); the transition should not be stored as a
//   normal one. Only that env is affected; counters().physics_resets counts it.
// Actions:
// - Shape must be num_envs x act_dim; a wrong shape throws core::Error(kUsage).
// - A NaN, ±Inf or |a| > 1e10 entry throws core::Error(kNumerical) naming the env and dimension,
//   before any env is stepped (MuJoCo would otherwise zero every control silently).
// - Finite values outside [-1, 1] are clipped and counted (counters().clipped_action_values).
// Determinism: env i draws its reset noise from the stream (seed, reset_stream, i) and writes
// only its own rows, so every buffer is byte-identical for any thread count and chunking.
// Step and Reset allocate nothing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string_view>
#include <vector>

#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "core/tensor_view.h"
#include "vecenv/task.h"

namespace pbac::vecenv {

struct VecEnvConfig {
  int num_envs = 1;
  uint64_t seed = 0;
  // kEnvReset for training envs, kEvalEnvReset for evaluation envs: never the same numbers.
  core::StreamPurpose reset_stream = core::StreamPurpose::kEnvReset;
  int chunk_size = 0;  // envs per pool task; 0 = automatic (about 16 chunks)

  void Validate() const;  // throws core::Error(kUsage)
};

// Where Step writes: views into caller-owned memory, row i = env i.
struct StepOutput {
  core::MatrixView<float> obs;        // num_envs x obs_dim
  core::MatrixView<float> final_obs;  // num_envs x obs_dim, distinct from obs
  float* reward = nullptr;            // num_envs
  uint8_t* terminated = nullptr;      // num_envs, 0 or 1
  uint8_t* truncated = nullptr;       // num_envs, 0 or 1
  uint8_t* physics_reset = nullptr;   // num_envs, 0 or 1
  // Optional (null: not computed): num_envs x 2, the coverage projection (TaskSpec::coverage) of
  // the state the step reached, before any autoreset; NaN after a physics fault or when the task
  // defines no projection.
  float* projection = nullptr;
  // Optional (null: not computed): num_envs, 0 or 1: the task's success (StepOutcome::success,
  // TaskSpec::has_success) in the state the step reached, before any autoreset, so that on the
  // step that ends an episode it is the success of that episode's last step (Meta-World's
  // info["success"] at step 500); 0 after a physics fault and for tasks without has_success.
  uint8_t* success = nullptr;
};

// Per-env counters, cumulative since construction.
struct EnvCounters {
  int64_t steps = 0;                  // the same for every env: each Step steps them all
  int64_t episodes = 0;               // ended episodes (terminated or truncated)
  int64_t physics_resets = 0;
  int64_t clipped_action_values = 0;  // action entries clipped to [-1, 1]

  EnvCounters& operator+=(const EnvCounters& o);
};

class VecEnv {
 public:
  // Validates the config and creates num_envs instances of `task` (one mjData each).
  VecEnv(std::shared_ptr<const Task> task, const VecEnvConfig& config);

  const TaskSpec& spec() const { return task_->spec(); }
  const std::shared_ptr<const Task>& task() const { return task_; }
  int num_envs() const { return config_.num_envs; }
  // Envs per pool task in Reset and Step (the config's value, or the automatic one).
  int64_t chunk_size() const;

  // Starts a new episode in every env and writes the first observations.
  void Reset(core::ThreadPool& pool, core::MatrixView<float> obs);
  // One step of every env (see the file comment). Reset must have been called once.
  void Step(core::ThreadPool& pool, core::MatrixView<const float> actions, const StepOutput& out);

  EnvCounters counters(int env) const;
  EnvCounters TotalCounters() const;
  // Env i's reset stream becomes (seed, reset_stream, (epoch << 32) | i), fresh: evaluation
  // envs take epoch = the evaluation's index, so that no evaluation depends on an earlier (or
  // abandoned) one. Construction uses epoch 0. epoch < 2^32.
  void ReseedResetStreams(uint64_t epoch);
  int episode_step(int env) const { return static_cast<int>(steps_ - slots_[env].episode_start); }
  // Env i's instance, for tests and diagnostics; not while Step or Reset runs.
  EnvInstance& env(int i) { return *slots_[i].instance; }
  const EnvInstance& env(int i) const { return *slots_[i].instance; }

  // Checkpoint sections prefix.{shape, slots, last_obs, instances}: every env's episode step,
  // counters, reset stream and instance state (EnvInstance::SaveState), so that after LoadState
  // into a VecEnv of the same task, num_envs and seed, Step and Reset continue byte-identically.
  // LoadState refuses (kInputData) another task shape or env count and returns how many envs
  // could only be rebuilt approximately (another MuJoCo build; 0 normally). Not while stepping.
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  int LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  // Whole cache lines per env: envs on different threads never share a written line. What a
  // step reads comes first, in one line that a step writes only when an event happens (a reset,
  // a clip, a fault); the reset stream, used only at resets, after it. Every line a step writes
  // follows the env when the pool moves it to another thread, and on the ~1 µs tasks that
  // shows (reacher, 16 envs at 2 threads: this order, the clipped action on the stack and
  // MujocoEnvInstance's unchanged last op left unwritten lifted the ratio to the raw physics
  // loop from 0.946 to 0.962; counting steps once per Step, not per env, then to 0.953 on a
  // busier machine where the step before it measured 0.936). The episode step is
  // steps_ - episode_start.
  struct alignas(64) Slot {
    std::unique_ptr<EnvInstance> instance;
    int64_t episode_start = 0;  // steps_ when the env's current episode began
    int64_t episodes = 0, physics_resets = 0, clipped_action_values = 0;  // see EnvCounters
    core::RngStream rng;
  };
  static_assert(offsetof(Slot, rng) <= 64, "the fields a step touches share one cache line");
  // The most actuators a task may have (Humanoid has 17): a step's clipped action is a stack
  // array of this size.
  static constexpr int kMaxActDim = 64;

  void CheckActions(core::MatrixView<const float> actions) const;
  void CheckOutput(const StepOutput& out) const;
  void StepOne(int i, const float* action, const StepOutput& out);

  std::shared_ptr<const Task> task_;
  VecEnvConfig config_;
  std::vector<Slot> slots_;
  int64_t steps_ = 0;  // Step calls since construction (or as loaded): each env's step count
  size_t last_obs_stride_ = 0;   // floats per env row, whole cache lines
  std::vector<float> last_obs_;  // num_envs rows of obs_dim: the obs each env acts from
  bool was_reset_ = false;
};

// Owning buffers sized for one VecEnv, for callers that do not manage their own.
struct StepBuffers {
  explicit StepBuffers(const VecEnv& env);
  StepOutput view();
  core::MatrixView<float> obs_view();

  int num_envs, obs_dim;
  std::vector<float> obs, final_obs, reward;
  std::vector<uint8_t> terminated, truncated, physics_reset;
};

}  // namespace pbac::vecenv
