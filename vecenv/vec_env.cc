#include "vecenv/vec_env.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "core/config.h"
#include "core/error.h"
#include "vecenv/mujoco_model.h"

namespace pbac::vecenv {
namespace {

// Finite values beyond this are as unusable as Inf (MuJoCo's mjMAXVAL is 1e10).
constexpr float kMaxActionMagnitude = 1e10f;
constexpr int64_t kTargetChunks = 16;

// Floats per row of per-env scratch: whole cache lines, so that envs stepped on different
// threads never write the same line.
size_t PaddedToCacheLine(int floats) {
  constexpr size_t kFloatsPerLine = 64 / sizeof(float);
  return (static_cast<size_t>(floats) + kFloatsPerLine - 1) / kFloatsPerLine * kFloatsPerLine;
}

bool AllFinite(const float* x, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(x[i])) return false;
  }
  return true;
}

}  // namespace

void VecEnvConfig::Validate() const {
  core::RequireConfig(num_envs >= 1, "env.num_envs", num_envs, "an integer >= 1");
  core::RequireConfig(chunk_size >= 0, "env.chunk_size", chunk_size, ">= 0 (0 = automatic)");
}

EnvCounters& EnvCounters::operator+=(const EnvCounters& o) {
  steps += o.steps;
  episodes += o.episodes;
  physics_resets += o.physics_resets;
  clipped_action_values += o.clipped_action_values;
  return *this;
}

VecEnv::VecEnv(std::shared_ptr<const Task> task, const VecEnvConfig& config)
    : task_(std::move(task)), config_(config) {
  PBAC_CHECK(task_ != nullptr, "VecEnv needs a task");
  config_.Validate();
  slots_.reserve(config_.num_envs);
  for (int i = 0; i < config_.num_envs; ++i) {
    slots_.push_back(Slot{.instance = task_->MakeInstance(),
                          .rng = core::RngStream(config_.seed, config_.reset_stream, i)});
  }
  PBAC_CHECK(spec().act_dim <= kMaxActDim, "{}: act_dim {} > {}", spec().id, spec().act_dim,
             kMaxActDim);
  last_obs_stride_ = PaddedToCacheLine(spec().obs_dim);
  last_obs_.resize(static_cast<size_t>(config_.num_envs) * last_obs_stride_);
}

int64_t VecEnv::chunk_size() const {
  if (config_.chunk_size > 0) return config_.chunk_size;
  return std::max<int64_t>(1, config_.num_envs / kTargetChunks);
}

void VecEnv::ReseedResetStreams(uint64_t epoch) {
  PBAC_CHECK(epoch < (uint64_t{1} << 32), "reset epoch {} too large", epoch);
  for (int i = 0; i < num_envs(); ++i) {
    slots_[i].rng = core::RngStream(config_.seed, config_.reset_stream,
                                    (epoch << 32) | static_cast<uint64_t>(i));
  }
}

EnvCounters VecEnv::counters(int env) const {
  const Slot& s = slots_[env];
  return {steps_, s.episodes, s.physics_resets, s.clipped_action_values};
}

EnvCounters VecEnv::TotalCounters() const {
  EnvCounters total;
  for (int i = 0; i < num_envs(); ++i) total += counters(i);
  return total;
}

void VecEnv::Reset(core::ThreadPool& pool, core::MatrixView<float> obs) {
  if (obs.rows != num_envs() || obs.cols != spec().obs_dim) {
    core::Fail(core::ErrorKind::kUsage, "{}: observation buffer is {}x{}, expected {}x{}",
               spec().id, obs.rows, obs.cols, num_envs(), spec().obs_dim);
  }
  const int obs_dim = spec().obs_dim;
  pool.ParallelFor(num_envs(), chunk_size(), [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      Slot& slot = slots_[i];
      SetCurrentEnvIndex(static_cast<int>(i));
      slot.instance->Reset(slot.rng, obs.row(i));
      slot.episode_start = steps_;
      std::memcpy(&last_obs_[i * last_obs_stride_], obs.row(i), sizeof(float) * obs_dim);
    }
    SetCurrentEnvIndex(-1);
  });
  was_reset_ = true;
}

void VecEnv::CheckActions(core::MatrixView<const float> actions) const {
  const int act_dim = spec().act_dim;
  if (actions.rows != num_envs()) {
    core::Fail(core::ErrorKind::kUsage, "{}: action batch has {} rows, expected {} (one per env)",
               spec().id, actions.rows, num_envs());
  }
  if (actions.cols != act_dim) {
    core::Fail(core::ErrorKind::kUsage, "{}: actions have {} values per env, expected act_dim {}",
               spec().id, actions.cols, act_dim);
  }
  // This check runs on the caller's thread before the parallel step, so it is kept to one
  // vectorised pass: for IEEE floats, |a| > max or NaN exactly when the bits of |a|, read as an
  // unsigned integer, exceed those of max. The failing entry is looked up only when there is one.
  const auto magnitude_bits = [](float a) { return std::bit_cast<uint32_t>(a) & 0x7fffffffu; };
  const uint32_t max_bits = magnitude_bits(kMaxActionMagnitude);
  uint32_t largest = 0;
  for (int64_t k = 0; k < actions.size(); ++k) {
    largest = std::max(largest, magnitude_bits(actions.data[k]));
  }
  if (largest <= max_bits) [[likely]] return;
  const auto unusable = [&](float a) { return magnitude_bits(a) > max_bits; };
  for (int64_t k = 0; k < actions.size(); ++k) {
    if (unusable(actions.data[k])) {
      core::Fail(core::ErrorKind::kNumerical,
                 "{}: env {}: action[{}] = {}; expected a finite value in [-1, 1]", spec().id,
                 k / act_dim, k % act_dim, actions.data[k]);
    }
  }
}

void VecEnv::CheckOutput(const StepOutput& out) const {
  const int obs_dim = spec().obs_dim;
  const bool shapes_ok = out.obs.rows == num_envs() && out.obs.cols == obs_dim &&
                         out.final_obs.rows == num_envs() && out.final_obs.cols == obs_dim;
  if (!shapes_ok || out.obs.data == nullptr || out.final_obs.data == nullptr ||
      out.reward == nullptr || out.terminated == nullptr || out.truncated == nullptr ||
      out.physics_reset == nullptr) {
    core::Fail(core::ErrorKind::kUsage,
               "{}: step output needs obs and final_obs of {}x{} and reward, terminated, "
               "truncated, physics_reset of {}",
               spec().id, num_envs(), obs_dim, num_envs());
  }
  if (out.obs.data == out.final_obs.data) {
    core::Fail(core::ErrorKind::kUsage, "{}: obs and final_obs must be distinct buffers", spec().id);
  }
}

void VecEnv::Step(core::ThreadPool& pool, core::MatrixView<const float> actions,
                  const StepOutput& out) {
  if (!was_reset_) core::Fail(core::ErrorKind::kUsage, "{}: Step called before Reset", spec().id);
  CheckActions(actions);
  CheckOutput(out);
  pool.ParallelFor(num_envs(), chunk_size(), [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) StepOne(static_cast<int>(i), actions.row(i), out);
    SetCurrentEnvIndex(-1);
  });
  ++steps_;
}

void VecEnv::StepOne(int i, const float* action, const StepOutput& out) {
  const TaskSpec& s = spec();
  Slot& slot = slots_[i];
  SetCurrentEnvIndex(i);

  // On the stack, not in per-env memory: written every step, it would be one more cache line
  // that follows the env from thread to thread.
  std::array<float, kMaxActDim> clipped_storage;
  float* clipped = clipped_storage.data();
  int clipped_values = 0;
  for (int j = 0; j < s.act_dim; ++j) {
    clipped[j] = std::clamp(action[j], -1.0f, 1.0f);
    clipped_values += clipped[j] != action[j];
  }
  if (clipped_values != 0) slot.clipped_action_values += clipped_values;

  float* final_obs = out.final_obs.row(i);
  float* last_obs = &last_obs_[static_cast<size_t>(i) * last_obs_stride_];
  StepOutcome outcome = slot.instance->Step(clipped, final_obs);
  if (!outcome.physics_fault &&
      !(AllFinite(final_obs, s.obs_dim) && std::isfinite(outcome.reward))) [[unlikely]] {
    outcome = StepOutcome::PhysicsFault();
  }
  if (outcome.physics_fault) [[unlikely]] {
    std::memcpy(final_obs, last_obs, sizeof(float) * s.obs_dim);
    ++slot.physics_resets;
  }

  const int64_t steps_after = steps_ + 1;  // steps_ counts this Step once every env is done
  const bool truncated =
      outcome.physics_fault || steps_after - slot.episode_start >= s.max_episode_steps;
  out.reward[i] = static_cast<float>(outcome.reward);
  out.terminated[i] = outcome.terminated;
  out.truncated[i] = truncated;
  out.physics_reset[i] = outcome.physics_fault;
  if (out.projection != nullptr) {
    float* xy = out.projection + 2 * static_cast<size_t>(i);
    if (outcome.physics_fault || !slot.instance->Project(xy)) {
      xy[0] = xy[1] = std::numeric_limits<float>::quiet_NaN();
    }
  }
  // Before the autoreset below: the success of the state this step reached.
  if (out.success != nullptr) out.success[i] = outcome.success && !outcome.physics_fault;

  float* obs = out.obs.row(i);
  if (outcome.terminated || truncated) [[unlikely]] {
    ++slot.episodes;
    slot.instance->Reset(slot.rng, obs);
    slot.episode_start = steps_after;
    std::memcpy(last_obs, obs, sizeof(float) * s.obs_dim);
  } else {
    // One pass for both copies: two memcpy calls of a few floats cost more than the copying
    // (about 1 % of reacher's step).
    for (int j = 0; j < s.obs_dim; ++j) last_obs[j] = obs[j] = final_obs[j];
  }
}

namespace {
// One env's bookkeeping in a checkpoint (no padding: equal states give equal bytes).
struct SlotRecord {
  int64_t episode_step;
  int64_t steps, episodes, physics_resets, clipped_action_values;
  core::RngStream::State rng;
};
static_assert(sizeof(SlotRecord) == 5 * 8 + sizeof(core::RngStream::State));
}  // namespace

void VecEnv::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  const int n = num_envs(), obs_dim = spec().obs_dim;
  const size_t state_bytes = slots_.front().instance->state_bytes();
  const std::array<int64_t, 5> shape = {n, obs_dim, spec().act_dim,
                                        static_cast<int64_t>(state_bytes), was_reset_ ? 1 : 0};
  core::AddValue(w, core::SectionName(prefix, "shape"), shape);
  std::vector<SlotRecord> records;
  std::vector<float> last_obs;
  std::vector<std::byte> instances(state_bytes * n);
  for (int i = 0; i < n; ++i) {
    const Slot& s = slots_[i];
    records.push_back({episode_step(i), steps_, s.episodes, s.physics_resets,
                       s.clipped_action_values, s.rng.state()});
    const float* row = &last_obs_[static_cast<size_t>(i) * last_obs_stride_];
    last_obs.insert(last_obs.end(), row, row + obs_dim);
    s.instance->SaveState(std::span(instances).subspan(state_bytes * i, state_bytes));
  }
  w.AddCopy(core::SectionName(prefix, "slots"), std::as_bytes(std::span<const SlotRecord>(records)));
  w.AddCopy(core::SectionName(prefix, "last_obs"), std::as_bytes(std::span<const float>(last_obs)));
  w.AddCopy(core::SectionName(prefix, "instances"), instances);
}

int VecEnv::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  const int n = num_envs(), obs_dim = spec().obs_dim;
  const size_t state_bytes = slots_.front().instance->state_bytes();
  const auto shape = core::ReadValue<std::array<int64_t, 5>>(r, core::SectionName(prefix, "shape"));
  if (shape[0] != n || shape[1] != obs_dim || shape[2] != spec().act_dim ||
      shape[3] != static_cast<int64_t>(state_bytes) || shape[4] < 0 || shape[4] > 1) {
    core::Fail(core::ErrorKind::kInputData,
               "checkpoint {}: its envs are {} x (obs {}, act {}, state {} bytes); this run has "
               "{} x (obs {}, act {}, state {} bytes) of {}",
               r.path().string(), shape[0], shape[1], shape[2], shape[3], n, obs_dim,
               spec().act_dim, state_bytes, spec().id);
  }
  std::vector<SlotRecord> records(n);
  core::ReadArray(r, core::SectionName(prefix, "slots"), std::span<SlotRecord>(records));
  std::vector<float> last_obs(static_cast<size_t>(n) * obs_dim);
  core::ReadArray(r, core::SectionName(prefix, "last_obs"), std::span<float>(last_obs));
  std::vector<std::byte> instances(state_bytes * n);
  core::ReadArray(r, core::SectionName(prefix, "instances"), std::span<std::byte>(instances));
  // The bookkeeping records are all checked before any env changes. All envs step together, so
  // they share one step count.
  for (int i = 0; i < n; ++i) {
    const SlotRecord& rec = records[i];
    if (rec.episode_step < 0 || rec.episode_step >= spec().max_episode_steps) {
      core::Fail(core::ErrorKind::kInputData, "checkpoint {}: env {} is at episode step {} of {}",
                 r.path().string(), i, rec.episode_step, spec().max_episode_steps);
    }
    if (rec.steps < rec.episode_step) {
      core::Fail(core::ErrorKind::kInputData,
                 "checkpoint {}: env {} has {} steps but is at episode step {}", r.path().string(),
                 i, rec.steps, rec.episode_step);
    }
    if (rec.steps != records[0].steps) {
      core::Fail(core::ErrorKind::kInputData,
                 "checkpoint {}: env {} has {} steps and env 0 {}; expected one count (all envs "
                 "step together)",
                 r.path().string(), i, rec.steps, records[0].steps);
    }
  }
  steps_ = records[0].steps;
  int approximate = 0;
  for (int i = 0; i < n; ++i) {
    Slot& s = slots_[i];
    const SlotRecord& rec = records[i];
    s.episode_start = steps_ - rec.episode_step;
    s.episodes = rec.episodes;
    s.physics_resets = rec.physics_resets;
    s.clipped_action_values = rec.clipped_action_values;
    s.rng.set_state(rec.rng);
    std::memcpy(&last_obs_[static_cast<size_t>(i) * last_obs_stride_], &last_obs[size_t(i) * obs_dim],
                sizeof(float) * obs_dim);
    SetCurrentEnvIndex(i);
    approximate += !s.instance->LoadState(std::span(instances).subspan(state_bytes * i, state_bytes),
                                          s.rng.key());
    SetCurrentEnvIndex(-1);
  }
  was_reset_ = shape[4] == 1;
  return approximate;
}

StepBuffers::StepBuffers(const VecEnv& env)
    : num_envs(env.num_envs()),
      obs_dim(env.spec().obs_dim),
      obs(static_cast<size_t>(num_envs) * obs_dim),
      final_obs(obs.size()),
      reward(num_envs),
      terminated(num_envs),
      truncated(num_envs),
      physics_reset(num_envs) {}

StepOutput StepBuffers::view() {
  return {obs_view(),          {final_obs.data(), num_envs, obs_dim}, reward.data(),
          terminated.data(),   truncated.data(),                      physics_reset.data()};
}

core::MatrixView<float> StepBuffers::obs_view() { return {obs.data(), num_envs, obs_dim}; }

}  // namespace pbac::vecenv
