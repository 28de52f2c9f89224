#include "agents/replay_buffer.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>

#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"

namespace pbac::agents {
namespace {

constexpr int64_t kInt64Max = std::numeric_limits<int64_t>::max();
constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;

// a * b, or INT64_MAX on overflow; a, b >= 0.
int64_t SaturatingMul(int64_t a, int64_t b) {
  int64_t r = 0;
  return __builtin_mul_overflow(a, b, &r) ? kInt64Max : r;
}

// The first whitespace-separated token of a small file, or "" if it cannot be read.
std::string FirstToken(const char* path) {
  std::ifstream in(path);
  std::string token;
  if (in) in >> token;
  return token;
}

// A positive decimal integer, or 0 ("max", empty, junk).
int64_t ParsePositive(const std::string& s) {
  if (s.empty() || s.size() > 19) return 0;
  int64_t v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return 0;
    v = v * 10 + (c - '0');
  }
  return v;
}

int64_t PhysicalMemoryBytes() {
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page_size = sysconf(_SC_PAGESIZE);
  if (pages > 0 && page_size > 0) return SaturatingMul(pages, page_size);
  // Fallback: "MemTotal:  131891520 kB" in /proc/meminfo.
  std::ifstream in("/proc/meminfo");
  std::string key, value;
  while (in >> key >> value) {
    if (key == "MemTotal:") return SaturatingMul(ParsePositive(value), 1024);
    std::getline(in, key);  // rest of the line
  }
  return 0;
}

// The cgroup memory limit of this container (v2, then v1), 0 if none is set or readable. Reads
// the cgroup mounted at /sys/fs/cgroup, which inside a container is the container's own.
int64_t CgroupMemoryLimitBytes() {
  int64_t limit = ParsePositive(FirstToken("/sys/fs/cgroup/memory.max"));
  if (limit == 0) limit = ParsePositive(FirstToken("/sys/fs/cgroup/memory/memory.limit_in_bytes"));
  return limit;
}

void CheckFlags(std::span<const uint8_t> flags, int64_t rows, std::string_view name) {
  for (int64_t r = 0; r < rows; ++r) {
    if (flags[r] > 1) {
      core::Fail(core::ErrorKind::kInputData, "replay buffer: {}[{}] = {}: expected 0 or 1", name,
                 r, flags[r]);
    }
  }
}

}  // namespace

MachineMemoryInfo MachineMemory() {
  MachineMemoryInfo info{PhysicalMemoryBytes(), "physical memory"};
  const int64_t cgroup = CgroupMemoryLimitBytes();
  if (cgroup > 0 && (info.bytes == 0 || cgroup < info.bytes)) {
    info = {cgroup, "cgroup memory limit"};
  }
  return info;
}

void ReplayBufferConfig::Validate() const {
  core::RequireConfig(capacity >= 1, "capacity", capacity, ">= 1");
  core::RequireConfig(obs_dim >= 1, "obs_dim", obs_dim, ">= 1");
  core::RequireConfig(act_dim >= 1, "act_dim", act_dim, ">= 1");
  core::RequireConfig(mask_width >= 0, "mask_width", mask_width, ">= 0");
  const int64_t bytes = ReplayBuffer::BytesNeeded(*this);
  if (bytes == kInt64Max) {
    core::Fail(core::ErrorKind::kUsage,
               "capacity = {}: a replay buffer with obs_dim {} and act_dim {} needs more than "
               "{:.1f} GiB, more than any machine can address",
               capacity, obs_dim, act_dim, static_cast<double>(bytes) / kGiB);
  }
  const MachineMemoryInfo memory = MachineMemory();
  if (memory.bytes > 0 && bytes > memory.bytes) {
    core::Fail(core::ErrorKind::kUsage,
               "capacity = {}: a replay buffer with obs_dim {} and act_dim {} needs about "
               "{:.1f} GiB, more than the {:.1f} GiB of {} on this machine",
               capacity, obs_dim, act_dim, static_cast<double>(bytes) / kGiB,
               static_cast<double>(memory.bytes) / kGiB, memory.source);
  }
}

SampledBatch::SampledBatch(int64_t batch_size_, int obs_dim_, int act_dim_, int mask_width_)
    : batch_size(batch_size_), obs_dim(obs_dim_), act_dim(act_dim_), mask_width(mask_width_) {
  PBAC_CHECK(batch_size_ >= 1 && obs_dim_ >= 1 && act_dim_ >= 1,
             "SampledBatch({}, {}, {}): every size must be >= 1", batch_size_, obs_dim_,
             act_dim_);
  const auto b = static_cast<size_t>(batch_size_);
  obs.resize(b * static_cast<size_t>(obs_dim_));
  action.resize(b * static_cast<size_t>(act_dim_));
  reward.resize(b);
  next_obs.resize(b * static_cast<size_t>(obs_dim_));
  terminated.resize(b);
  truncated.resize(b);
  indices.resize(b);
  masks.resize(b * static_cast<size_t>(mask_width_));
}

int64_t ReplayBuffer::BytesNeeded(const ReplayBufferConfig& config) {
  const int64_t cap = std::max<int64_t>(config.capacity, 0);
  const int64_t obs = std::max(config.obs_dim, 0);
  const int64_t act = std::max(config.act_dim, 0);
  // obs + next_obs + action + reward floats, terminated + truncated bytes, per row.
  const int64_t floats_per_row = 2 * obs + act + 1;
  // obs, act < 2^31: no overflow here.
  const int64_t bytes_per_row = static_cast<int64_t>(sizeof(float)) * floats_per_row +
                                2 + std::max(config.mask_width, 0);
  return SaturatingMul(cap, bytes_per_row);
}

ReplayBuffer::ReplayBuffer(const ReplayBufferConfig& config) : config_(config) {
  config_.Validate();
  const auto cap = static_cast<size_t>(config_.capacity);
  obs_.resize(cap * static_cast<size_t>(config_.obs_dim));
  action_.resize(cap * static_cast<size_t>(config_.act_dim));
  reward_.resize(cap);
  next_obs_.resize(cap * static_cast<size_t>(config_.obs_dim));
  terminated_.resize(cap);
  truncated_.resize(cap);
  masks_.resize(cap * static_cast<size_t>(config_.mask_width));
}

void ReplayBuffer::Add(core::MatrixView<const float> obs, core::MatrixView<const float> action,
                       std::span<const float> reward, core::MatrixView<const float> next_obs,
                       std::span<const uint8_t> terminated, std::span<const uint8_t> truncated,
                       std::span<const uint8_t> keep, std::span<const uint8_t> masks) {
  const int64_t n = obs.rows;
  PBAC_CHECK(obs.cols == config_.obs_dim && next_obs.cols == config_.obs_dim &&
                 action.cols == config_.act_dim,
             "replay Add: obs {} / next_obs {} / action {} columns, expected {} / {} / {}",
             obs.cols, next_obs.cols, action.cols, config_.obs_dim, config_.obs_dim,
             config_.act_dim);
  PBAC_CHECK(n >= 0 && action.rows == n && next_obs.rows == n &&
                 static_cast<int64_t>(reward.size()) == n &&
                 static_cast<int64_t>(terminated.size()) == n &&
                 static_cast<int64_t>(truncated.size()) == n &&
                 (keep.empty() || static_cast<int64_t>(keep.size()) == n) &&
                 static_cast<int64_t>(masks.size()) == n * config_.mask_width,
             "replay Add: rows obs {} action {} next_obs {} reward {} terminated {} truncated {} "
             "keep {} masks {} (of {}) must all match",
             n, action.rows, next_obs.rows, reward.size(), terminated.size(), truncated.size(),
             keep.size(), masks.size(), config_.mask_width);
  const size_t mask_bytes = static_cast<size_t>(config_.mask_width);
  const size_t obs_bytes = sizeof(float) * static_cast<size_t>(config_.obs_dim);
  const size_t act_bytes = sizeof(float) * static_cast<size_t>(config_.act_dim);
  for (int64_t i = 0; i < n; ++i) {
    if (!keep.empty() && keep[i] == 0) continue;
    const int64_t w = cursor_.write_index;
    std::memcpy(obs_.data() + w * config_.obs_dim, obs.row(i), obs_bytes);
    std::memcpy(action_.data() + w * config_.act_dim, action.row(i), act_bytes);
    reward_[w] = reward[i];
    std::memcpy(next_obs_.data() + w * config_.obs_dim, next_obs.row(i), obs_bytes);
    terminated_[w] = terminated[i] != 0 ? 1 : 0;
    truncated_[w] = truncated[i] != 0 ? 1 : 0;
    if (mask_bytes > 0) std::memcpy(&masks_[w * mask_bytes], &masks[i * mask_bytes], mask_bytes);
    cursor_.write_index = (w + 1 == config_.capacity) ? 0 : w + 1;
    if (cursor_.size < config_.capacity) ++cursor_.size;
    ++cursor_.num_added;
  }
}

void ReplayBuffer::DrawIndices(int64_t batch_size, core::RngStream& rng, SampledBatch& out) const {
  if (cursor_.size == 0) {
    core::Fail(core::ErrorKind::kInternal,
               "replay buffer: cannot sample a batch of {} from an empty buffer (no transition "
               "has been added yet)",
               batch_size);
  }
  PBAC_CHECK(batch_size >= 1 && out.batch_size == batch_size &&
                 out.obs_dim == config_.obs_dim && out.act_dim == config_.act_dim &&
                 out.mask_width == config_.mask_width,
             "replay Sample: batch of {} into a SampledBatch of {} x (obs {}, act {}); buffer has "
             "obs {}, act {}",
             batch_size, out.batch_size, out.obs_dim, out.act_dim, config_.obs_dim,
             config_.act_dim);
  const auto b = static_cast<size_t>(batch_size);
  PBAC_CHECK(out.indices.size() == b && out.reward.size() == b && out.terminated.size() == b &&
                 out.truncated.size() == b &&
                 out.obs.size() == b * static_cast<size_t>(config_.obs_dim) &&
                 out.next_obs.size() == b * static_cast<size_t>(config_.obs_dim) &&
                 out.action.size() == b * static_cast<size_t>(config_.act_dim),
             "replay Sample: SampledBatch arrays were resized after construction");
  const auto size = static_cast<uint64_t>(cursor_.size);
  for (int64_t k = 0; k < batch_size; ++k) {
    out.indices[k] = static_cast<int64_t>(rng.UniformInt(size));
  }
}

void ReplayBuffer::Gather(int64_t begin, int64_t end, SampledBatch& out) const {
  const int64_t od = config_.obs_dim;
  const int64_t ad = config_.act_dim;
  const size_t obs_bytes = sizeof(float) * static_cast<size_t>(od);
  const size_t act_bytes = sizeof(float) * static_cast<size_t>(ad);
  for (int64_t k = begin; k < end; ++k) {
    const int64_t r = out.indices[k];
    std::memcpy(out.obs.data() + k * od, obs_.data() + r * od, obs_bytes);
    std::memcpy(out.action.data() + k * ad, action_.data() + r * ad, act_bytes);
    out.reward[k] = reward_[r];
    std::memcpy(out.next_obs.data() + k * od, next_obs_.data() + r * od, obs_bytes);
    out.terminated[k] = terminated_[r];
    out.truncated[k] = truncated_[r];
    const size_t m = static_cast<size_t>(config_.mask_width);
    if (m > 0) std::memcpy(&out.masks[k * m], &masks_[r * m], m);
  }
}

void ReplayBuffer::Sample(int64_t batch_size, core::RngStream& rng, SampledBatch& out) const {
  DrawIndices(batch_size, rng, out);
  Gather(0, batch_size, out);
}

void ReplayBuffer::Sample(core::ThreadPool& pool, int64_t batch_size, core::RngStream& rng,
                          SampledBatch& out) const {
  DrawIndices(batch_size, rng, out);
  pool.ParallelFor(batch_size, kGatherChunkRows,
                   [&](int64_t begin, int64_t end) { Gather(begin, end, out); });
}

namespace {
template <typename T>
std::span<const T> FirstRows(const std::vector<T>& x, int64_t rows, int width) {
  return std::span<const T>(x).first(static_cast<size_t>(rows) * width);
}
template <typename T>
std::span<T> FirstRows(std::vector<T>& x, int64_t rows, int width) {
  return std::span<T>(x).first(static_cast<size_t>(rows) * width);
}
}  // namespace

void ReplayBuffer::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  const std::array<int64_t, 3> shape = {config_.capacity, config_.obs_dim, config_.act_dim};
  core::AddValue(w, SectionName(prefix, "shape"), shape);
  const std::array<int64_t, 3> cursor = {cursor_.size, cursor_.write_index, cursor_.num_added};
  core::AddValue(w, SectionName(prefix, "cursor"), cursor);
  const int64_t n = cursor_.size;
  core::AddArray(w, SectionName(prefix, "obs"), FirstRows(obs_, n, config_.obs_dim));
  core::AddArray(w, SectionName(prefix, "action"), FirstRows(action_, n, config_.act_dim));
  core::AddArray(w, SectionName(prefix, "reward"), FirstRows(reward_, n, 1));
  core::AddArray(w, SectionName(prefix, "next_obs"), FirstRows(next_obs_, n, config_.obs_dim));
  core::AddArray(w, SectionName(prefix, "terminated"), FirstRows(terminated_, n, 1));
  core::AddArray(w, SectionName(prefix, "truncated"), FirstRows(truncated_, n, 1));
  if (config_.mask_width > 0) {
    core::AddArray(w, SectionName(prefix, "masks"), FirstRows(masks_, n, config_.mask_width));
  }
}

void ReplayBuffer::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  const auto shape = core::ReadValue<std::array<int64_t, 3>>(r, SectionName(prefix, "shape"));
  if (shape[0] != config_.capacity || shape[1] != config_.obs_dim || shape[2] != config_.act_dim) {
    core::Fail(core::ErrorKind::kInputData,
               "checkpoint {}: its replay buffer has capacity {}, obs_dim {}, act_dim {}; this "
               "run has {}, {}, {}",
               r.path().string(), shape[0], shape[1], shape[2], config_.capacity, config_.obs_dim,
               config_.act_dim);
  }
  const auto c = core::ReadValue<std::array<int64_t, 3>>(r, SectionName(prefix, "cursor"));
  const Cursor cursor{c[0], c[1], c[2]};
  if (cursor.size < 0 || cursor.size > config_.capacity) {
    Restore(cursor);  // throws with the full explanation
  }
  const int64_t n = cursor.size;
  core::ReadArray(r, SectionName(prefix, "obs"), FirstRows(obs_, n, config_.obs_dim));
  core::ReadArray(r, SectionName(prefix, "action"), FirstRows(action_, n, config_.act_dim));
  core::ReadArray(r, SectionName(prefix, "reward"), FirstRows(reward_, n, 1));
  core::ReadArray(r, SectionName(prefix, "next_obs"), FirstRows(next_obs_, n, config_.obs_dim));
  core::ReadArray(r, SectionName(prefix, "terminated"), FirstRows(terminated_, n, 1));
  core::ReadArray(r, SectionName(prefix, "truncated"), FirstRows(truncated_, n, 1));
  if (config_.mask_width > 0) {
    core::ReadArray(r, SectionName(prefix, "masks"), FirstRows(masks_, n, config_.mask_width));
  }
  Restore(cursor);
}

void ReplayBuffer::Restore(const Cursor& cursor) {
  const int64_t cap = config_.capacity;
  if (cursor.size < 0 || cursor.size > cap || cursor.write_index < 0 ||
      cursor.write_index >= cap || (cursor.size < cap && cursor.write_index != cursor.size) ||
      cursor.num_added < cursor.size) {
    core::Fail(core::ErrorKind::kInputData,
               "replay buffer: size {}, write_index {}, num_added {} is not a valid position in "
               "a ring of capacity {} (expected 0 <= size <= capacity, 0 <= write_index < "
               "capacity, write_index == size while not full, num_added >= size)",
               cursor.size, cursor.write_index, cursor.num_added, cap);
  }
  CheckFlags(terminated_, cursor.size, "terminated");
  CheckFlags(truncated_, cursor.size, "truncated");
  cursor_ = cursor;
}

}  // namespace pbac::agents
