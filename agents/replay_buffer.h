// Replay buffer: a fixed-capacity FIFO ring of transitions in float32 structure-of-arrays storage,
// sampled uniformly with replacement (../shared/spec/algorithms.md §1.4).
//
//   agents::ReplayBuffer replay({.capacity = 1'000'000, .obs_dim = 11, .act_dim = 3});
//   agents::SampledBatch batch(256, replay.config());      // allocated once
//   core::RngStream sample_rng(seed, core::StreamPurpose::kReplaySample, 0);
//   ...
//   // after envs.Step(pool, actions, buf.view()); keep[i] = !buf.physics_reset[i]
//   replay.Add(obs_before, actions, buf.reward, final_obs, buf.terminated, buf.truncated, keep);
//   replay.Sample(256, sample_rng, batch);
//
// Storage, row r of each array is one transition:
//   obs [capacity x obs_dim], action [capacity x act_dim], reward [capacity],
//   next_obs [capacity x obs_dim], terminated [capacity] (uint8 0/1), truncated [capacity] (uint8).
// next_obs is the observation the step reached (VecEnv's final_obs), never the reset observation.
// Only `terminated` stops bootstrapping: the Bellman target is r + γ(1 - terminated)·V(s').
// `truncated` (time limit, physics fault) still bootstraps; it is stored for diagnostics and so a
// checkpoint keeps everything the env reported.
//
// Ring: rows are written at write_index(), which advances by one per stored row and wraps to 0
// at capacity; once full, each new row overwrites the oldest one. Before the first wrap the filled
// rows are [0, size()); after it, all rows. So the filled part is always the prefix [0, size()).
//
// Determinism: Add writes the kept rows in row order, so the contents depend only on the sequence
// of Add calls. Sample draws its indices in order from the caller's stream (one UniformInt(size)
// per index), so the same stream state and contents give the same batch; the ThreadPool overload
// draws the indices the same way and gathers rows in fixed chunks: byte-identical output.
// Neither Add nor Sample allocates.
//
// Checkpoints: SaveState stores the shape, cursor() and the filled rows; LoadState into a buffer
// of the same config restores them and checks, as Restore does, that the cursor and the flags
// are consistent.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "core/tensor_view.h"

namespace pbac::agents {

struct ReplayBufferConfig {
  int64_t capacity = 1'000'000;  // rows
  int obs_dim = 0;
  int act_dim = 0;
  // Bytes of per-member masks stored with each transition (SUNRISE's bootstrap masks, drawn
  // at insertion); 0: none.
  int mask_width = 0;

  // Throws core::Error(kUsage) for capacity < 1, obs_dim < 1, act_dim < 1, or a buffer whose
  // BytesNeeded exceeds the memory of this machine (MachineMemory), before anything is allocated.
  void Validate() const;
};

// The memory a process may use: the smaller of physical memory (sysconf / MemTotal) and the
// cgroup memory limit, if one is set. bytes = 0 when neither can be read (the check is skipped).
struct MachineMemoryInfo {
  int64_t bytes = 0;
  std::string_view source;  // "physical memory" or "cgroup memory limit"
};
MachineMemoryInfo MachineMemory();

// One sampled minibatch, SoA like the buffer, owned by the caller and allocated once.
struct SampledBatch {
  SampledBatch() = default;
  SampledBatch(int64_t rows, int obs_width, int act_width, int mask_width = 0);
  SampledBatch(int64_t rows, const ReplayBufferConfig& config)
      : SampledBatch(rows, config.obs_dim, config.act_dim, config.mask_width) {}

  int64_t batch_size = 0;
  int obs_dim = 0;
  int act_dim = 0;
  std::vector<float> obs;             // batch_size x obs_dim
  std::vector<float> action;          // batch_size x act_dim
  std::vector<float> reward;          // batch_size
  std::vector<float> next_obs;        // batch_size x obs_dim
  std::vector<uint8_t> terminated;    // batch_size, 0 or 1
  std::vector<uint8_t> truncated;     // batch_size, 0 or 1
  std::vector<int64_t> indices;       // batch_size: the buffer row each sample came from
  int mask_width = 0;
  std::vector<uint8_t> masks;         // batch_size x mask_width (the rows' insertion masks)

  core::MatrixView<const float> obs_view() const { return {obs.data(), batch_size, obs_dim}; }
  core::MatrixView<const float> action_view() const {
    return {action.data(), batch_size, act_dim};
  }
  core::MatrixView<const float> next_obs_view() const {
    return {next_obs.data(), batch_size, obs_dim};
  }
};

class ReplayBuffer {
 public:
  // Where the ring stands; with the arrays, the buffer's whole state.
  struct Cursor {
    int64_t size = 0;         // filled rows, <= capacity
    int64_t write_index = 0;  // the row the next transition goes to, in [0, capacity)
    int64_t num_added = 0;    // rows stored since construction (>= size), for logs
  };

  // Validates the config (core::Error kUsage) and allocates all storage, zero-filled.
  explicit ReplayBuffer(const ReplayBufferConfig& config);
  ReplayBuffer(const ReplayBuffer&) = delete;
  ReplayBuffer& operator=(const ReplayBuffer&) = delete;
  ReplayBuffer(ReplayBuffer&&) = default;
  ReplayBuffer& operator=(ReplayBuffer&&) = default;

  // Bytes of storage a buffer with this config holds (saturates at INT64_MAX; no overflow).
  static int64_t BytesNeeded(const ReplayBufferConfig& config);

  // Stores one transition per row i (one row per env), in row order, skipping rows with
  // keep[i] == 0 when keep is not empty. obs, action and next_obs must have the same number of
  // rows n and the config's widths; reward, terminated, truncated (and keep, if given) have n
  // entries. More rows than capacity in one call is allowed: later rows overwrite earlier ones,
  // exactly as with n calls of one row. masks [n x mask_width] when mask_width > 0 (else
  // empty). A shape mismatch is a bug: core::Error(kInternal).
  void Add(core::MatrixView<const float> obs, core::MatrixView<const float> action,
           std::span<const float> reward, core::MatrixView<const float> next_obs,
           std::span<const uint8_t> terminated, std::span<const uint8_t> truncated,
           std::span<const uint8_t> keep = {}, std::span<const uint8_t> masks = {});

  // Draws batch_size row indices uniformly with replacement from [0, size()), in order, each with
  // rng.UniformInt(size()), and gathers those rows into out (which must have been built with
  // batch_size and this buffer's dims). Sampling an empty buffer, or a mismatched out, throws
  // core::Error(kInternal): the learner must not sample before the first Add.
  void Sample(int64_t batch_size, core::RngStream& rng, SampledBatch& out) const;
  // Same result, byte for byte; the gather runs on the pool in chunks of kGatherChunkRows rows.
  void Sample(core::ThreadPool& pool, int64_t batch_size, core::RngStream& rng,
              SampledBatch& out) const;
  static constexpr int64_t kGatherChunkRows = 64;

  const ReplayBufferConfig& config() const { return config_; }
  int64_t capacity() const { return config_.capacity; }
  int obs_dim() const { return config_.obs_dim; }
  int act_dim() const { return config_.act_dim; }
  int64_t size() const { return cursor_.size; }
  int64_t write_index() const { return cursor_.write_index; }
  int64_t num_added() const { return cursor_.num_added; }
  bool empty() const { return cursor_.size == 0; }
  bool full() const { return cursor_.size == config_.capacity; }
  const Cursor& cursor() const { return cursor_; }

  // The storage, capacity rows each (row-major, obs_dim / act_dim / 1 values per row).
  std::span<const float> obs() const { return obs_; }
  std::span<const float> action() const { return action_; }
  std::span<const float> reward() const { return reward_; }
  std::span<const float> next_obs() const { return next_obs_; }
  std::span<const uint8_t> terminated() const { return terminated_; }
  std::span<const uint8_t> truncated() const { return truncated_; }
  std::span<const uint8_t> masks() const { return masks_; }  // capacity x mask_width

  // Sets the ring position after the arrays were loaded. Throws core::Error(kInputData) unless
  // 0 <= size <= capacity, 0 <= write_index < capacity, write_index == size when size < capacity
  // (the ring fills from row 0 before it wraps), num_added >= size, and every flag in rows
  // [0, size) is 0 or 1. On error the buffer is unchanged.
  void Restore(const Cursor& cursor);

  // Checkpoint sections prefix.{shape, cursor, obs, action, reward, next_obs, terminated,
  // truncated} and prefix.masks with masks, the arrays holding the filled rows only. LoadState refuses (kInputData) a
  // checkpoint of another capacity or dims and checks the cursor as Restore does; after an
  // error the rows are unspecified (a failed load ends the run).
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  void Gather(int64_t begin, int64_t end, SampledBatch& out) const;
  void DrawIndices(int64_t batch_size, core::RngStream& rng, SampledBatch& out) const;  // + checks

  ReplayBufferConfig config_;
  Cursor cursor_;
  std::vector<float> obs_, action_, reward_, next_obs_;
  std::vector<uint8_t> terminated_, truncated_, masks_;
};

}  // namespace pbac::agents
