// agents/replay_buffer.h: FIFO ring order, keep mask, sampling (consistency, uniformity, with
// replacement, determinism), config validation incl. the memory pre-flight (spec F3), restore,
// checkpoint state.
#include "agents/replay_buffer.h"

#include <unistd.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"

// Counts heap allocations while g_count_allocations is set (for the no-allocation test).
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<int64_t> g_allocations{0};
}  // namespace

// noinline: GCC 12 otherwise inlines these and flags free() of a new'd pointer
// (-Wmismatched-new-delete), although new and delete here are a matching malloc/free pair.
__attribute__((noinline)) void* operator new(std::size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  }
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
__attribute__((noinline)) void operator delete(void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace pbac::agents {
namespace {

using core::ErrorKind;

constexpr int kObs = 2;
constexpr int kAct = 1;

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// The distinctive transition number t: every field can be checked against t alone.
struct Rows {
  std::vector<float> obs, action, reward, next_obs;
  std::vector<uint8_t> terminated, truncated;
  int64_t n = 0;

  void Push(int64_t t) {
    const float f = static_cast<float>(t);
    obs.insert(obs.end(), {f, f + 0.5f});
    action.push_back(-f);
    reward.push_back(10.0f * f);
    next_obs.insert(next_obs.end(), {f + 1.0f, f + 1.5f});
    terminated.push_back(t % 3 == 0 ? 1 : 0);
    truncated.push_back(t % 2 == 0 ? 1 : 0);
    ++n;
  }
  void AddTo(ReplayBuffer& rb, std::span<const uint8_t> keep = {}) const {
    rb.Add({obs.data(), n, kObs}, {action.data(), n, kAct}, reward, {next_obs.data(), n, kObs},
           terminated, truncated, keep);
  }
};

Rows MakeRows(int64_t first, int64_t count) {
  Rows rows;
  for (int64_t t = first; t < first + count; ++t) rows.Push(t);
  return rows;
}

// Checks that buffer row r holds transition t.
void ExpectRowIs(const ReplayBuffer& rb, int64_t r, int64_t t) {
  SCOPED_TRACE(fmt::format("row {} should hold transition {}", r, t));
  const float f = static_cast<float>(t);
  EXPECT_EQ(rb.obs()[r * kObs + 0], f);
  EXPECT_EQ(rb.obs()[r * kObs + 1], f + 0.5f);
  EXPECT_EQ(rb.action()[r], -f);
  EXPECT_EQ(rb.reward()[r], 10.0f * f);
  EXPECT_EQ(rb.next_obs()[r * kObs + 0], f + 1.0f);
  EXPECT_EQ(rb.next_obs()[r * kObs + 1], f + 1.5f);
  EXPECT_EQ(rb.terminated()[r], t % 3 == 0 ? 1 : 0);
  EXPECT_EQ(rb.truncated()[r], t % 2 == 0 ? 1 : 0);
}

ReplayBufferConfig SmallConfig(int64_t capacity) {
  return {.capacity = capacity, .obs_dim = kObs, .act_dim = kAct};
}

ErrorKind KindOf(const auto& fn) {
  try {
    fn();
  } catch (const core::Error& e) {
    return e.kind();
  }
  ADD_FAILURE() << "no core::Error thrown";
  return ErrorKind::kInternal;
}

std::string MessageOf(const auto& fn) {
  try {
    fn();
  } catch (const core::Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no core::Error thrown";
  return "";
}

// ---- config -------------------------------------------------------------------------------------

TEST(ReplayBufferConfig, RefusesBadSizes) {
  EXPECT_NO_THROW(SmallConfig(1).Validate());
  for (int64_t cap : {int64_t{0}, int64_t{-1}}) {
    ReplayBufferConfig c = SmallConfig(cap);
    EXPECT_EQ(KindOf([&] { c.Validate(); }), ErrorKind::kUsage);
    EXPECT_EQ(MessageOf([&] { c.Validate(); }), fmt::format("capacity = {}: expected >= 1", cap));
    EXPECT_EQ(KindOf([&] { ReplayBuffer rb(c); }), ErrorKind::kUsage);
  }
  ReplayBufferConfig c = SmallConfig(10);
  c.obs_dim = 0;
  EXPECT_EQ(MessageOf([&] { c.Validate(); }), "obs_dim = 0: expected >= 1");
  c.obs_dim = 2;
  c.act_dim = -3;
  EXPECT_EQ(MessageOf([&] { c.Validate(); }), "act_dim = -3: expected >= 1");
  EXPECT_EQ(KindOf([&] { ReplayBuffer rb(c); }), ErrorKind::kUsage);
}

TEST(ReplayBufferConfig, BytesNeeded) {
  // Per row: 4 bytes x (2*obs + act + 1) floats + 2 flag bytes.
  EXPECT_EQ(ReplayBuffer::BytesNeeded({.capacity = 10, .obs_dim = 3, .act_dim = 2}),
            10 * (4 * 9 + 2));
  EXPECT_EQ(ReplayBuffer::BytesNeeded({.capacity = 1'000'000, .obs_dim = 348, .act_dim = 17}),
            int64_t{1'000'000} * (4 * (2 * 348 + 17 + 1) + 2));
  // Saturates instead of overflowing.
  EXPECT_EQ(ReplayBuffer::BytesNeeded({.capacity = int64_t{1} << 62, .obs_dim = 348, .act_dim = 17}),
            std::numeric_limits<int64_t>::max());
  // The storage really is that big.
  ReplayBuffer rb({.capacity = 7, .obs_dim = 3, .act_dim = 2});
  const auto bytes = static_cast<int64_t>(
      sizeof(float) * (rb.obs().size() + rb.action().size() + rb.reward().size() +
                       rb.next_obs().size()) +
      rb.terminated().size() + rb.truncated().size());
  EXPECT_EQ(bytes, ReplayBuffer::BytesNeeded(rb.config()));
}

TEST(ReplayBufferConfig, AbsurdCapacityRefusedBeforeAllocation) {
  // Spec F3: 1e12 rows of Humanoid-sized transitions, about 2.6 PB. An allocation attempt would
  // throw std::bad_alloc (or be OOM-killed), not core::Error.
  const ReplayBufferConfig c{.capacity = 1'000'000'000'000, .obs_dim = 348, .act_dim = 17};
  const double gib = static_cast<double>(ReplayBuffer::BytesNeeded(c)) / (1024.0 * 1024 * 1024);
  const std::string estimate = fmt::format("{:.1f} GiB", gib);
  EXPECT_EQ(estimate, "2661719.9 GiB");
  EXPECT_EQ(KindOf([&] { c.Validate(); }), ErrorKind::kUsage);
  const std::string msg = MessageOf([&] { ReplayBuffer rb(c); });
  EXPECT_TRUE(Contains(msg, "capacity = 1000000000000: ")) << msg;
  EXPECT_TRUE(Contains(msg, "obs_dim 348 and act_dim 17")) << msg;
  EXPECT_TRUE(Contains(msg, "needs about " + estimate)) << msg;
  const MachineMemoryInfo memory = MachineMemory();
  ASSERT_GT(memory.bytes, 0);
  EXPECT_TRUE(Contains(msg, fmt::format("more than the {:.1f} GiB of {}",
                                        static_cast<double>(memory.bytes) / (1024.0 * 1024 * 1024),
                                        memory.source)))
      << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line";

  // Beyond int64 bytes: refused as well, without a bogus estimate.
  const ReplayBufferConfig huge{.capacity = int64_t{1} << 62, .obs_dim = 348, .act_dim = 17};
  EXPECT_EQ(KindOf([&] { ReplayBuffer rb(huge); }), ErrorKind::kUsage);
}

TEST(ReplayBufferConfig, RefusesJustOverMachineMemory) {
  const MachineMemoryInfo memory = MachineMemory();
  ASSERT_GT(memory.bytes, 0);
  EXPECT_TRUE(memory.source == "physical memory" || memory.source == "cgroup memory limit");
  // One row is 4 * (2*100 + 10 + 1) + 2 = 846 bytes; one row more than fits.
  const int64_t row = ReplayBuffer::BytesNeeded({.capacity = 1, .obs_dim = 100, .act_dim = 10});
  ASSERT_EQ(row, 846);
  ReplayBufferConfig c{.capacity = memory.bytes / row + 1, .obs_dim = 100, .act_dim = 10};
  EXPECT_EQ(KindOf([&] { c.Validate(); }), ErrorKind::kUsage);
  c.capacity = memory.bytes / row;  // fits (validation only; nothing is allocated)
  EXPECT_NO_THROW(c.Validate());
}

// ---- Add: ring order ----------------------------------------------------------------------------

TEST(ReplayBufferAdd, FillsFromRowZeroThenOverwritesOldestFirst) {
  constexpr int64_t kCap = 5;
  ReplayBuffer rb(SmallConfig(kCap));
  EXPECT_TRUE(rb.empty());
  EXPECT_EQ(rb.write_index(), 0);

  // Batches of 1, 2 and 2 rows: exactly capacity. Transition t goes to row t % kCap.
  int64_t next = 0;
  for (int64_t batch : {1, 2, 2}) {
    MakeRows(next, batch).AddTo(rb);
    next += batch;
    EXPECT_EQ(rb.size(), std::min(next, kCap));
    EXPECT_EQ(rb.write_index(), next % kCap);
    EXPECT_EQ(rb.num_added(), next);
  }
  EXPECT_TRUE(rb.full());
  EXPECT_EQ(rb.write_index(), 0);
  for (int64_t r = 0; r < kCap; ++r) ExpectRowIs(rb, r, r);

  // One more: overwrites row 0 (the oldest), nothing else.
  MakeRows(5, 1).AddTo(rb);
  EXPECT_EQ(rb.size(), kCap);
  EXPECT_EQ(rb.write_index(), 1);
  ExpectRowIs(rb, 0, 5);
  for (int64_t r = 1; r < kCap; ++r) ExpectRowIs(rb, r, r);

  // A batch that crosses the end of the array: rows 1..4 then 0, 1.
  MakeRows(6, 6).AddTo(rb);
  EXPECT_EQ(rb.write_index(), 2);
  EXPECT_EQ(rb.num_added(), 12);
  // Transitions 7..11 are the newest five; t sits in row t % 5.
  for (int64_t t = 7; t < 12; ++t) ExpectRowIs(rb, t % kCap, t);
}

TEST(ReplayBufferAdd, CapacityOne) {
  ReplayBuffer rb(SmallConfig(1));
  for (int64_t t = 0; t < 3; ++t) {
    MakeRows(t, 1).AddTo(rb);
    EXPECT_EQ(rb.size(), 1);
    EXPECT_EQ(rb.write_index(), 0);
    ExpectRowIs(rb, 0, t);
  }
}

TEST(ReplayBufferAdd, BatchLargerThanCapacityKeepsTheNewestRows) {
  ReplayBuffer rb(SmallConfig(4));
  MakeRows(0, 11).AddTo(rb);  // rows wrap twice within one call
  EXPECT_EQ(rb.size(), 4);
  EXPECT_EQ(rb.write_index(), 11 % 4);
  for (int64_t t = 7; t < 11; ++t) ExpectRowIs(rb, t % 4, t);
}

TEST(ReplayBufferAdd, EmptyBatchIsANoOp) {
  ReplayBuffer rb(SmallConfig(4));
  MakeRows(0, 0).AddTo(rb);
  EXPECT_EQ(rb.size(), 0);
  EXPECT_EQ(rb.num_added(), 0);
}

TEST(ReplayBufferAdd, KeepMaskSkipsRowsAndKeepsOrder) {
  ReplayBuffer rb(SmallConfig(3));
  const std::vector<uint8_t> keep = {1, 0, 1, 0, 0, 1};
  MakeRows(0, 6).AddTo(rb, keep);
  EXPECT_EQ(rb.size(), 3);
  EXPECT_EQ(rb.num_added(), 3);
  EXPECT_EQ(rb.write_index(), 0);
  ExpectRowIs(rb, 0, 0);
  ExpectRowIs(rb, 1, 2);
  ExpectRowIs(rb, 2, 5);
  // All-zero mask: nothing changes.
  const std::vector<uint8_t> none(4, 0);
  MakeRows(10, 4).AddTo(rb, none);
  EXPECT_EQ(rb.num_added(), 3);
  ExpectRowIs(rb, 0, 0);
  // Any non-zero keep byte keeps the row; flags are stored as 0/1.
  const std::vector<uint8_t> keep2 = {7};
  Rows one = MakeRows(20, 1);
  one.terminated[0] = 5;
  one.AddTo(rb, keep2);
  EXPECT_EQ(rb.terminated()[0], 1);
}

TEST(ReplayBufferAdd, ContentsDependOnlyOnTheRowSequence) {
  // The same 23 transitions (with a mask) in batches of 4 or one by one: identical buffers.
  ReplayBuffer batched(SmallConfig(7)), single(SmallConfig(7));
  std::vector<uint8_t> keep;
  for (int64_t t = 0; t < 23; ++t) keep.push_back(t % 5 == 3 ? 0 : 1);
  for (int64_t t = 0; t < 23; t += 4) {
    const int64_t n = std::min<int64_t>(4, 23 - t);
    MakeRows(t, n).AddTo(batched, std::span<const uint8_t>(keep).subspan(t, n));
  }
  for (int64_t t = 0; t < 23; ++t) {
    MakeRows(t, 1).AddTo(single, std::span<const uint8_t>(keep).subspan(t, 1));
  }
  EXPECT_EQ(batched.size(), single.size());
  EXPECT_EQ(batched.write_index(), single.write_index());
  EXPECT_EQ(batched.num_added(), 19);
  auto same = [](auto a, auto b) { return std::equal(a.begin(), a.end(), b.begin(), b.end()); };
  EXPECT_TRUE(same(batched.obs(), single.obs()));
  EXPECT_TRUE(same(batched.action(), single.action()));
  EXPECT_TRUE(same(batched.reward(), single.reward()));
  EXPECT_TRUE(same(batched.next_obs(), single.next_obs()));
  EXPECT_TRUE(same(batched.terminated(), single.terminated()));
  EXPECT_TRUE(same(batched.truncated(), single.truncated()));
}

TEST(ReplayBufferAdd, ShapeMismatchIsInternalError) {
  ReplayBuffer rb(SmallConfig(4));
  Rows rows = MakeRows(0, 2);
  // obs with the wrong width.
  EXPECT_EQ(KindOf([&] {
              rb.Add({rows.obs.data(), 1, 4}, {rows.action.data(), 1, kAct}, rows.reward,
                     {rows.next_obs.data(), 1, kObs}, rows.terminated, rows.truncated);
            }),
            ErrorKind::kInternal);
  // reward with the wrong length.
  EXPECT_EQ(KindOf([&] {
              rb.Add({rows.obs.data(), 2, kObs}, {rows.action.data(), 2, kAct},
                     std::span<const float>(rows.reward).first(1), {rows.next_obs.data(), 2, kObs},
                     rows.terminated, rows.truncated);
            }),
            ErrorKind::kInternal);
  // keep mask with the wrong length.
  const std::vector<uint8_t> keep = {1, 1, 1};
  EXPECT_EQ(KindOf([&] { rows.AddTo(rb, keep); }), ErrorKind::kInternal);
  EXPECT_EQ(rb.size(), 0);
}

// ---- Sample -------------------------------------------------------------------------------------

TEST(ReplayBufferSample, EmptyBufferRefused) {
  ReplayBuffer rb(SmallConfig(4));
  SampledBatch batch(8, rb.config());
  core::RngStream rng(1, core::StreamPurpose::kReplaySample, 0);
  const std::string msg = MessageOf([&] { rb.Sample(8, rng, batch); });
  EXPECT_TRUE(Contains(msg, "empty")) << msg;
  EXPECT_EQ(KindOf([&] { rb.Sample(8, rng, batch); }), ErrorKind::kInternal);
  core::ThreadPool pool(2);
  EXPECT_EQ(KindOf([&] { rb.Sample(pool, 8, rng, batch); }), ErrorKind::kInternal);
  // A refused sample draws nothing.
  EXPECT_EQ(rng.state().block, 0u);
  EXPECT_EQ(rng.state().used, 4u);
}

TEST(ReplayBufferSample, MismatchedBatchIsInternalError) {
  ReplayBuffer rb(SmallConfig(4));
  MakeRows(0, 2).AddTo(rb);
  core::RngStream rng(1, core::StreamPurpose::kReplaySample, 0);
  SampledBatch batch(8, rb.config());
  EXPECT_EQ(KindOf([&] { rb.Sample(4, rng, batch); }), ErrorKind::kInternal);
  SampledBatch wrong_dims(8, 3, kAct);
  EXPECT_EQ(KindOf([&] { rb.Sample(8, rng, wrong_dims); }), ErrorKind::kInternal);
  batch.obs.resize(3);
  EXPECT_EQ(KindOf([&] { rb.Sample(8, rng, batch); }), ErrorKind::kInternal);
}

TEST(ReplayBufferSample, SampledRowsAreTheStoredRows) {
  constexpr int64_t kCap = 37;
  ReplayBuffer rb(SmallConfig(kCap));
  MakeRows(0, 50).AddTo(rb);  // wrapped: transitions 13..49
  SampledBatch batch(500, rb.config());
  core::RngStream rng(3, core::StreamPurpose::kReplaySample, 0);
  rb.Sample(500, rng, batch);
  for (int64_t k = 0; k < 500; ++k) {
    const int64_t r = batch.indices[k];
    ASSERT_GE(r, 0);
    ASSERT_LT(r, kCap);
    for (int d = 0; d < kObs; ++d) {
      EXPECT_EQ(batch.obs[k * kObs + d], rb.obs()[r * kObs + d]);
      EXPECT_EQ(batch.next_obs[k * kObs + d], rb.next_obs()[r * kObs + d]);
    }
    EXPECT_EQ(batch.action[k], rb.action()[r]);
    EXPECT_EQ(batch.reward[k], rb.reward()[r]);
    EXPECT_EQ(batch.terminated[k], rb.terminated()[r]);
    EXPECT_EQ(batch.truncated[k], rb.truncated()[r]);
    // And all fields belong to one transition t (no field from a neighbouring row).
    const auto t = static_cast<int64_t>(batch.obs[k * kObs]);
    EXPECT_GE(t, 13);
    EXPECT_EQ(t % kCap, r);
    EXPECT_EQ(batch.obs_view().row(k)[1], static_cast<float>(t) + 0.5f);
    EXPECT_EQ(batch.action_view().row(k)[0], -static_cast<float>(t));
    EXPECT_EQ(batch.reward[k], 10.0f * static_cast<float>(t));
    EXPECT_EQ(batch.next_obs_view().row(k)[0], static_cast<float>(t + 1));
    EXPECT_EQ(batch.terminated[k], t % 3 == 0 ? 1 : 0);
    EXPECT_EQ(batch.truncated[k], t % 2 == 0 ? 1 : 0);
  }
}

TEST(ReplayBufferSample, UniformOverTheFilledRowsOnly) {
  // 8 of 10 rows filled: indices must cover [0, 8) uniformly and never reach rows 8, 9.
  ReplayBuffer rb(SmallConfig(10));
  MakeRows(0, 8).AddTo(rb);
  constexpr int64_t kBatch = 1000;
  constexpr int kRounds = 80;
  SampledBatch batch(kBatch, rb.config());
  core::RngStream rng(2024, core::StreamPurpose::kReplaySample, 0);
  std::vector<int64_t> counts(10, 0);
  for (int round = 0; round < kRounds; ++round) {
    rb.Sample(kBatch, rng, batch);
    for (int64_t r : batch.indices) ++counts[r];
  }
  EXPECT_EQ(counts[8] + counts[9], 0);
  const double expected = static_cast<double>(kBatch * kRounds) / 8.0;
  double chi2 = 0.0;
  for (int r = 0; r < 8; ++r) {
    const double d = static_cast<double>(counts[r]) - expected;
    chi2 += d * d / expected;
  }
  // 7 degrees of freedom: P(chi2 > 24.32) = 0.001. The seed is fixed, so this never flakes.
  EXPECT_LT(chi2, 24.32) << "chi-square " << chi2;
  EXPECT_GT(chi2, 0.0);
}

TEST(ReplayBufferSample, WithReplacement) {
  ReplayBuffer rb(SmallConfig(16));
  MakeRows(0, 4).AddTo(rb);
  // A batch larger than the buffer is fine, and has repeats.
  SampledBatch batch(64, rb.config());
  core::RngStream rng(5, core::StreamPurpose::kReplaySample, 0);
  rb.Sample(64, rng, batch);
  std::vector<int> seen(4, 0);
  for (int64_t r : batch.indices) ++seen[r];
  for (int c : seen) EXPECT_GT(c, 1);
  // A buffer of one row: every draw is row 0.
  ReplayBuffer one(SmallConfig(3));
  MakeRows(0, 1).AddTo(one);
  SampledBatch b3(3, one.config());
  one.Sample(3, rng, b3);
  EXPECT_EQ(b3.indices, (std::vector<int64_t>{0, 0, 0}));
}

TEST(ReplayBufferSample, IndicesAreUniformIntDrawsInOrder) {
  ReplayBuffer rb(SmallConfig(100));
  MakeRows(0, 61).AddTo(rb);
  SampledBatch batch(33, rb.config());
  core::RngStream rng(9, core::StreamPurpose::kReplaySample, 0);
  core::RngStream reference(9, core::StreamPurpose::kReplaySample, 0);
  for (int round = 0; round < 3; ++round) {
    rb.Sample(33, rng, batch);
    for (int64_t k = 0; k < 33; ++k) {
      EXPECT_EQ(batch.indices[k], static_cast<int64_t>(reference.UniformInt(61)));
    }
  }
  // The stream advanced by exactly those draws.
  EXPECT_EQ(rng.NextU64(), reference.NextU64());
}

TEST(ReplayBufferSample, Deterministic) {
  auto fill = [] {
    auto rb = std::make_unique<ReplayBuffer>(SmallConfig(50));
    MakeRows(0, 73).AddTo(*rb);
    return rb;
  };
  auto a = fill();
  auto b = fill();
  SampledBatch ba(128, a->config()), bb(128, b->config()), bc(128, a->config());
  core::RngStream ra(17, core::StreamPurpose::kReplaySample, 0);
  core::RngStream rb_(17, core::StreamPurpose::kReplaySample, 0);
  core::RngStream rc(18, core::StreamPurpose::kReplaySample, 0);
  a->Sample(128, ra, ba);
  b->Sample(128, rb_, bb);
  a->Sample(128, rc, bc);
  EXPECT_EQ(ba.indices, bb.indices);
  EXPECT_EQ(ba.obs, bb.obs);
  EXPECT_EQ(ba.reward, bb.reward);
  EXPECT_NE(ba.indices, bc.indices);  // another seed, other rows
}

TEST(ReplayBufferSample, ThreadPoolGatherIsByteIdentical) {
  ReplayBuffer rb({.capacity = 300, .obs_dim = 17, .act_dim = 6});
  // Rows of arbitrary values.
  core::RngStream fill(1, core::StreamPurpose::kTest, 0);
  std::vector<float> obs(400 * 17), act(400 * 6), rew(400), next(400 * 17);
  std::vector<uint8_t> term(400), trunc(400);
  for (float& v : obs) v = static_cast<float>(fill.Normal());
  for (float& v : act) v = static_cast<float>(fill.Uniform(-1, 1));
  for (float& v : rew) v = static_cast<float>(fill.Normal());
  for (float& v : next) v = static_cast<float>(fill.Normal());
  for (auto& v : term) v = fill.Bernoulli(0.1) ? 1 : 0;
  for (auto& v : trunc) v = fill.Bernoulli(0.1) ? 1 : 0;
  rb.Add({obs.data(), 400, 17}, {act.data(), 400, 6}, rew, {next.data(), 400, 17}, term, trunc);

  constexpr int64_t kBatch = 1000;  // not a multiple of the chunk size
  SampledBatch serial(kBatch, rb.config()), parallel(kBatch, rb.config());
  core::RngStream r1(7, core::StreamPurpose::kReplaySample, 0);
  core::RngStream r2(7, core::StreamPurpose::kReplaySample, 0);
  core::ThreadPool pool(4);
  for (int round = 0; round < 3; ++round) {
    rb.Sample(kBatch, r1, serial);
    rb.Sample(pool, kBatch, r2, parallel);
    EXPECT_EQ(serial.indices, parallel.indices);
    EXPECT_EQ(serial.obs, parallel.obs);
    EXPECT_EQ(serial.action, parallel.action);
    EXPECT_EQ(serial.reward, parallel.reward);
    EXPECT_EQ(serial.next_obs, parallel.next_obs);
    EXPECT_EQ(serial.terminated, parallel.terminated);
    EXPECT_EQ(serial.truncated, parallel.truncated);
  }
}

TEST(ReplayBuffer, AddAndSampleDoNotAllocate) {
  ReplayBuffer rb(SmallConfig(6));
  const Rows rows = MakeRows(0, 4);
  const std::vector<uint8_t> keep = {1, 0, 1, 1};
  SampledBatch batch(32, rb.config());
  core::RngStream rng(1, core::StreamPurpose::kReplaySample, 0);
  const float* obs_data = rb.obs().data();
  g_allocations = 0;
  g_count_allocations = true;
  for (int i = 0; i < 5; ++i) {
    rows.AddTo(rb);
    rows.AddTo(rb, keep);
    rb.Sample(32, rng, batch);
  }
  g_count_allocations = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(rb.obs().data(), obs_data);
}

// ---- checkpoint state ---------------------------------------------------------------------------

// A checkpoint file in the test's temp folder, removed at the end of the test.
class TempCheckpoint {
 public:
  TempCheckpoint()
      : path_(std::filesystem::temp_directory_path() /
              fmt::format("pbac_replay_{}_{}.pbac", ::getpid(),
                          ::testing::UnitTest::GetInstance()->current_test_info()->name())) {}
  ~TempCheckpoint() { std::filesystem::remove(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

TEST(ReplayBufferCheckpoint, SavedStateLoadsAndSamplesIdentically) {
  for (int64_t added : {int64_t{0}, int64_t{4}, int64_t{13}}) {  // empty, partly filled, wrapped
    SCOPED_TRACE(added);
    ReplayBuffer src(SmallConfig(9));
    MakeRows(0, added).AddTo(src);
    TempCheckpoint file;
    core::CheckpointWriter w;
    src.SaveState(w, "replay");
    w.Commit(file.path());
    // Only the filled rows are stored.
    const core::CheckpointReader r = core::CheckpointReader::Open(file.path());
    EXPECT_EQ(r.Section("replay.obs").size, static_cast<uint64_t>(src.size()) * kObs * 4);
    ReplayBuffer dst(src.config());
    MakeRows(100, 5).AddTo(dst);  // whatever was there is replaced
    dst.LoadState(r, "replay");
    EXPECT_EQ(dst.size(), src.size());
    EXPECT_EQ(dst.write_index(), src.write_index());
    EXPECT_EQ(dst.num_added(), added);
    for (int64_t row = 0; row < dst.size(); ++row) {
      EXPECT_EQ(dst.obs()[row * kObs], src.obs()[row * kObs]);
      EXPECT_EQ(dst.truncated()[row], src.truncated()[row]);
    }
    if (added == 0) continue;
    SampledBatch a(64, src.config()), b(64, dst.config());
    core::RngStream ra(4, core::StreamPurpose::kReplaySample, 0);
    core::RngStream rb(4, core::StreamPurpose::kReplaySample, 0);
    src.Sample(64, ra, a);
    dst.Sample(64, rb, b);
    EXPECT_EQ(a.indices, b.indices);
    EXPECT_EQ(a.obs, b.obs);
    EXPECT_EQ(a.next_obs, b.next_obs);
    // And both continue the ring at the same place.
    MakeRows(13, 2).AddTo(src);
    MakeRows(13, 2).AddTo(dst);
    EXPECT_EQ(dst.write_index(), src.write_index());
    ExpectRowIs(dst, (src.write_index() + 8) % 9, 14);
  }
}

TEST(ReplayBufferCheckpoint, RefusesAnotherShapeAndBadFlags) {
  ReplayBuffer src(SmallConfig(9));
  MakeRows(0, 3).AddTo(src);
  TempCheckpoint file;
  core::CheckpointWriter w;
  src.SaveState(w, "replay");
  w.Commit(file.path());
  const core::CheckpointReader r = core::CheckpointReader::Open(file.path());
  ReplayBuffer other(SmallConfig(10));
  const std::string msg = MessageOf([&] { other.LoadState(r, "replay"); });
  EXPECT_TRUE(Contains(msg, "capacity 9, obs_dim 2, act_dim 1; this run has 10, 2, 1")) << msg;
  EXPECT_EQ(KindOf([&] { other.LoadState(r, "replay"); }), ErrorKind::kInputData);

  // A crafted checkpoint whose flags are not 0/1 (valid CRCs: written by a writer).
  const Rows rows = MakeRows(0, 3);
  std::vector<uint8_t> bad_truncated = rows.truncated;
  bad_truncated[1] = 2;
  const std::array<int64_t, 3> shape = {9, kObs, kAct}, cursor = {3, 3, 3};
  core::CheckpointWriter crafted;
  core::AddValue(crafted, "replay.shape", shape);
  core::AddValue(crafted, "replay.cursor", cursor);
  core::AddArray(crafted, "replay.obs", std::span<const float>(rows.obs));
  core::AddArray(crafted, "replay.action", std::span<const float>(rows.action));
  core::AddArray(crafted, "replay.reward", std::span<const float>(rows.reward));
  core::AddArray(crafted, "replay.next_obs", std::span<const float>(rows.next_obs));
  core::AddArray(crafted, "replay.terminated", std::span<const uint8_t>(rows.terminated));
  core::AddArray(crafted, "replay.truncated", std::span<const uint8_t>(bad_truncated));
  TempCheckpoint bad;
  crafted.Commit(bad.path());
  ReplayBuffer dst(SmallConfig(9));
  const std::string flag_msg =
      MessageOf([&] { dst.LoadState(core::CheckpointReader::Open(bad.path()), "replay"); });
  EXPECT_TRUE(Contains(flag_msg, "truncated[1] = 2")) << flag_msg;
}

// SUNRISE's insertion masks: stored with their row (kept rows only), overwritten with it,
// gathered with it, checkpointed with it; their bytes count in BytesNeeded.
TEST(ReplayBufferMasks, TravelWithTheirRows) {
  constexpr int kWidth = 3;
  ReplayBufferConfig config = SmallConfig(5);
  const int64_t without = ReplayBuffer::BytesNeeded(config);
  config.mask_width = kWidth;
  EXPECT_EQ(ReplayBuffer::BytesNeeded(config), without + 5 * kWidth);
  ReplayBuffer rb(config);
  const auto mask_of = [](int64_t t, int i) { return static_cast<uint8_t>((t >> i) & 1); };
  const auto add = [&](int64_t first, int64_t count, std::span<const uint8_t> keep) {
    const Rows rows = MakeRows(first, count);
    std::vector<uint8_t> masks;
    for (int64_t t = first; t < first + count; ++t) {
      for (int i = 0; i < kWidth; ++i) masks.push_back(mask_of(t, i));
    }
    rb.Add({rows.obs.data(), rows.n, kObs}, {rows.action.data(), rows.n, kAct}, rows.reward,
           {rows.next_obs.data(), rows.n, kObs}, rows.terminated, rows.truncated, keep, masks);
  };
  const std::vector<uint8_t> keep = {1, 0, 1, 1};
  add(0, 4, keep);  // rows 0, 1, 2 hold transitions 0, 2, 3
  add(4, 4, {});    // 4 -> row 3, 5 -> row 4, 6 -> row 0, 7 -> row 1 (ring)
  const std::vector<int64_t> held = {6, 7, 3, 4, 5};
  for (int64_t r = 0; r < 5; ++r) {
    ExpectRowIs(rb, r, held[r]);
    for (int i = 0; i < kWidth; ++i) EXPECT_EQ(rb.masks()[r * kWidth + i], mask_of(held[r], i));
  }
  SampledBatch batch(16, rb.config());
  core::RngStream rng(2, core::StreamPurpose::kReplaySample, 0);
  rb.Sample(16, rng, batch);
  for (int64_t k = 0; k < 16; ++k) {
    for (int i = 0; i < kWidth; ++i) {
      EXPECT_EQ(batch.masks[k * kWidth + i], mask_of(held[batch.indices[k]], i));
    }
  }
  TempCheckpoint file;
  core::CheckpointWriter w;
  rb.SaveState(w, "replay");
  w.Commit(file.path());
  ReplayBuffer loaded(config);
  loaded.LoadState(core::CheckpointReader::Open(file.path()), "replay");
  EXPECT_EQ(std::vector<uint8_t>(loaded.masks().begin(), loaded.masks().end()),
            std::vector<uint8_t>(rb.masks().begin(), rb.masks().end()));
  // Masks of the wrong size are a caller bug.
  const Rows rows = MakeRows(0, 2);
  const std::vector<uint8_t> short_masks(2 * kWidth - 1, 1);
  EXPECT_EQ(KindOf([&] {
              rb.Add({rows.obs.data(), 2, kObs}, {rows.action.data(), 2, kAct}, rows.reward,
                     {rows.next_obs.data(), 2, kObs}, rows.terminated, rows.truncated, {},
                     short_masks);
            }),
            ErrorKind::kInternal);
}

TEST(ReplayBufferRestore, RefusesInconsistentCursorsAndFlags) {
  ReplayBuffer rb(SmallConfig(5));
  MakeRows(0, 3).AddTo(rb);
  const ReplayBuffer::Cursor before = rb.cursor();
  using C = ReplayBuffer::Cursor;
  for (const C& c : {C{-1, 0, 0}, C{6, 0, 6}, C{5, 5, 5}, C{5, -1, 5}, C{3, 2, 3}, C{3, 3, 2}}) {
    SCOPED_TRACE(fmt::format("size {} write_index {} num_added {}", c.size, c.write_index,
                             c.num_added));
    EXPECT_EQ(KindOf([&] { rb.Restore(c); }), ErrorKind::kInputData);
    EXPECT_EQ(rb.size(), before.size);
    EXPECT_EQ(rb.write_index(), before.write_index);
  }
  EXPECT_NO_THROW(rb.Restore(C{5, 2, 12}));  // full: any write index
  EXPECT_NO_THROW(rb.Restore(C{0, 0, 0}));   // empty
  EXPECT_EQ(KindOf([&] { SampledBatch b(1, rb.config());
                         core::RngStream r(1, core::StreamPurpose::kReplaySample, 0);
                         rb.Sample(1, r, b); }),
            ErrorKind::kInternal);
}

}  // namespace
}  // namespace pbac::agents
