// core/rng.h: counter-based Philox4x64-10 streams keyed by (seed, purpose, index).
//
// Statistical checks use fixed seeds (so they are deterministic) and bounds of 5 standard errors
// (or a chi-square quantile at p = 1e-6), so a correct generator passes them for essentially any
// seed while a biased one fails.
#include "core/rng.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"

namespace pbac::core {
namespace {

constexpr int kDraws = 200'000;

std::vector<uint64_t> Draw(RngStream& rng, int count) {
  std::vector<uint64_t> out(count);
  for (auto& x : out) x = rng.NextU64();
  return out;
}

std::vector<uint64_t> Draw(const StreamKey& key, int count) {
  RngStream rng(key);
  return Draw(rng, count);
}

// Number of positions at which two equally long sequences agree.
int Matches(const std::vector<uint64_t>& a, const std::vector<uint64_t>& b) {
  int matches = 0;
  for (size_t i = 0; i < a.size(); ++i) matches += a[i] == b[i] ? 1 : 0;
  return matches;
}

// 64-bit words consumed by a stream so far, from its state.
uint64_t WordsConsumed(const RngStream& rng) {
  const RngStream::State& s = rng.state();
  return s.block * 4 - (4 - s.used);
}

// ---- keys and determinism -----------------------------------------------------------------------

TEST(RngStream, SameKeyGivesSameSequence) {
  RngStream a(42, StreamPurpose::kEnvReset, 3);
  RngStream b(StreamKey{42, StreamPurpose::kEnvReset, 3});
  EXPECT_EQ(Draw(a, 1000), Draw(b, 1000));

  // A copy continues exactly where the original is.
  RngStream c = a;
  EXPECT_EQ(Draw(a, 37), Draw(c, 37));
  EXPECT_EQ(a.key().seed, 42u);
  EXPECT_EQ(a.key().purpose, StreamPurpose::kEnvReset);
  EXPECT_EQ(a.key().index, 3u);
}

TEST(RngStream, DifferentSeedPurposeOrIndexGiveDifferentSequences) {
  const StreamKey base{42, StreamPurpose::kEnvReset, 3};
  const std::vector<uint64_t> ref = Draw(base, 64);
  const StreamKey others[] = {
      {43, StreamPurpose::kEnvReset, 3},
      {0, StreamPurpose::kEnvReset, 3},
      {42, StreamPurpose::kEvalEnvReset, 3},
      {42, StreamPurpose::kTest, 3},
      {42, StreamPurpose::kEnvReset, 2},
      {42, StreamPurpose::kEnvReset, 4},
      {42, StreamPurpose::kEnvReset, (uint64_t{1} << 48) - 1},
  };
  for (const StreamKey& key : others) {
    // Two independent 64-bit sequences agree at a given position with probability 2^-64.
    EXPECT_EQ(Matches(ref, Draw(key, 64)), 0)
        << "seed " << key.seed << " purpose " << static_cast<uint32_t>(key.purpose) << " index "
        << key.index;
  }
  // Purpose and index occupy separate bits of the key: (purpose 1, index 2) vs (purpose 2,
  // index 1) must differ, as must streams that differ in the index's top bit.
  EXPECT_EQ(Matches(Draw({7, StreamPurpose::kEnvReset, 2}, 64),
                    Draw({7, StreamPurpose::kEvalEnvReset, 1}, 64)),
            0);
  EXPECT_EQ(Matches(Draw({7, StreamPurpose::kEnvReset, 0}, 64),
                    Draw({7, StreamPurpose::kEnvReset, uint64_t{1} << 47}, 64)),
            0);
}

TEST(RngStream, IndexAtOrAbove2To48Throws) {
  EXPECT_NO_THROW(RngStream(1, StreamPurpose::kTest, (uint64_t{1} << 48) - 1));
  for (uint64_t index : {uint64_t{1} << 48, (uint64_t{1} << 48) + 5, ~uint64_t{0}}) {
    try {
      RngStream rng(1, StreamPurpose::kTest, index);
      ADD_FAILURE() << "no throw for index " << index;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInternal);
      EXPECT_NE(std::string(e.what()).find("2^48"), std::string::npos) << e.what();
    }
  }
}

// ---- RandomBlock --------------------------------------------------------------------------------

TEST(RandomBlock, IsAPureFunctionOfKeyAndCounter) {
  const StreamKey key{9, StreamPurpose::kBootstrapMask, 5};
  const std::array<uint64_t, 4> ctr = {17, 2, 3, 4};
  const auto first = RandomBlock(key, ctr);
  // Other calls in between (other keys, other counters, a stream in use) change nothing.
  RngStream noise(key);
  Draw(noise, 100);
  RandomBlock({10, StreamPurpose::kBootstrapMask, 5}, ctr);
  RandomBlock(key, {18, 2, 3, 4});
  EXPECT_EQ(RandomBlock(key, ctr), first);
  StreamKey copy = key;
  EXPECT_EQ(RandomBlock(copy, ctr), first);

  // Every counter word and every key field matters.
  const std::array<std::array<uint64_t, 4>, 4> counters = {{
      {18, 2, 3, 4}, {17, 3, 3, 4}, {17, 2, 4, 4}, {17, 2, 3, 5}}};
  for (const auto& c : counters) EXPECT_NE(RandomBlock(key, c), first);
  EXPECT_NE(RandomBlock({8, StreamPurpose::kBootstrapMask, 5}, ctr), first);
  EXPECT_NE(RandomBlock({9, StreamPurpose::kParameterInit, 5}, ctr), first);
  EXPECT_NE(RandomBlock({9, StreamPurpose::kBootstrapMask, 6}, ctr), first);
}

TEST(RandomBlock, EqualsWhatTheStreamDraws) {
  const StreamKey key{123456789, StreamPurpose::kReplaySample, 0};
  RngStream rng(key);
  for (uint64_t n = 0; n < 4 * 64 + 3; ++n) {
    const uint64_t expected = RandomBlock(key, {n / 4, 0, 0, 0})[n % 4];
    ASSERT_EQ(rng.NextU64(), expected) << "word " << n;
  }
  EXPECT_EQ(rng.state().block, 65u);
  EXPECT_EQ(rng.state().used, 3u);
}

// Random123's published known-answer vectors for Philox4x64-10 (examples/kat_vectors in the
// Random123 distribution): counter words, key words, output words. Our key is
// (seed, purpose << 48 | index), so each Philox key maps onto a StreamKey exactly.
TEST(RandomBlock, MatchesRandom123KnownAnswers) {
  struct Kat {
    std::array<uint64_t, 4> counter;
    uint64_t key0, key1;
    std::array<uint64_t, 4> expected;
  };
  const Kat kats[] = {
      {{0, 0, 0, 0},
       0,
       0,
       {0x16554d9eca36314cull, 0xdb20fe9d672d0fdcull, 0xd7e772cee186176bull,
        0x7e68b68aec7ba23bull}},
      {{~0ull, ~0ull, ~0ull, ~0ull},
       ~0ull,
       ~0ull,
       {0x87b092c3013fe90bull, 0x438c3c67be8d0224ull, 0x9cc7d7c69cd777b6ull,
        0xa09caebf594f0ba0ull}},
      {{0x243f6a8885a308d3ull, 0x13198a2e03707344ull, 0xa4093822299f31d0ull,
        0x082efa98ec4e6c89ull},
       0x452821e638d01377ull,
       0xbe5466cf34e90c6cull,
       {0xa528f45403e61d95ull, 0x38c72dbd566e9788ull, 0xa5a1610e72fd18b5ull,
        0x57bd43b5e52b7fe6ull}},
  };
  for (const Kat& kat : kats) {
    const StreamKey key{kat.key0, static_cast<StreamPurpose>(kat.key1 >> 48),
                        kat.key1 & ((uint64_t{1} << 48) - 1)};
    EXPECT_EQ(RandomBlock(key, kat.counter), kat.expected) << std::hex << kat.key0;
  }
  // The stream for the all-zero key draws the first vector's words from counter {0, 0, 0, 0}.
  RngStream zero(StreamKey{0, static_cast<StreamPurpose>(0), 0});
  EXPECT_EQ(zero.NextU64(), 0x16554d9eca36314cull);
  EXPECT_EQ(zero.NextU64(), 0xdb20fe9d672d0fdcull);
}

// ---- state and checkpoints ---------------------------------------------------------------------

// A mixed workload touching every draw type.
std::vector<double> Workload(RngStream& rng) {
  std::vector<double> out;
  for (int i = 0; i < 50; ++i) {
    out.push_back(rng.Normal());
    out.push_back(rng.Uniform());
    out.push_back(static_cast<double>(rng.UniformInt(1000)));
    out.push_back(rng.Normal());
    out.push_back(rng.Normal());  // odd count: leaves a spare normal pending at times
    out.push_back(rng.Bernoulli(0.5) ? 1.0 : 0.0);
    out.push_back(static_cast<double>(rng.NextU64() >> 12));
  }
  return out;
}

TEST(RngStream, StateRoundTripResumesExactSequence) {
  const StreamKey key{5, StreamPurpose::kPolicyNoise, 11};
  for (int skip : {0, 1, 3, 4, 5, 9}) {
    RngStream rng(key);
    Draw(rng, skip);  // mid-block and block-boundary positions
    const RngStream::State saved = rng.state();
    const std::vector<double> expected = Workload(rng);

    // Into a fresh stream with the same key.
    RngStream fresh(key);
    fresh.set_state(saved);
    EXPECT_EQ(Workload(fresh), expected) << "skip " << skip;

    // Back into the same stream after it moved on.
    rng.set_state(saved);
    EXPECT_EQ(Workload(rng), expected) << "skip " << skip;
  }
}

TEST(RngStream, StateRoundTripKeepsPendingSpareNormal) {
  const StreamKey key{77, StreamPurpose::kPolicyNoise, 0};
  RngStream rng(key);
  const double first = rng.Normal();
  const RngStream::State saved = rng.state();
  ASSERT_EQ(saved.has_spare_normal, 1u);
  EXPECT_EQ(saved.used, 2u);  // one Box-Muller pair consumed two words

  std::vector<double> expected;
  for (int i = 0; i < 9; ++i) expected.push_back(rng.Normal());
  EXPECT_EQ(expected[0], saved.spare_normal);  // the pending spare comes out next, unchanged

  RngStream restored(key);
  restored.set_state(saved);
  std::vector<double> got;
  for (int i = 0; i < 9; ++i) got.push_back(restored.Normal());
  EXPECT_EQ(got, expected);

  // Dropping the spare (what a checkpoint without it would do) changes the sequence.
  RngStream::State without_spare = saved;
  without_spare.has_spare_normal = 0;
  RngStream lossy(key);
  lossy.set_state(without_spare);
  EXPECT_NE(lossy.Normal(), expected[0]);
  EXPECT_NE(first, expected[0]);
}

TEST(RngStream, NormalPairConsumesTwoWords) {
  const StreamKey key{3, StreamPurpose::kTest, 0};
  RngStream rng(key);
  rng.Normal();
  rng.Normal();  // the spare: no words
  EXPECT_EQ(rng.NextU64(), RandomBlock(key, {0, 0, 0, 0})[2]);
}

// ---- distributions -----------------------------------------------------------------------------

TEST(RngStream, UniformMomentsAndRange) {
  RngStream rng(2024, StreamPurpose::kTest, 0);
  double sum = 0, sum_sq = 0, lo = 1, hi = 0;
  for (int i = 0; i < kDraws; ++i) {
    const double u = rng.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sum_sq += u * u;
    lo = std::min(lo, u);
    hi = std::max(hi, u);
  }
  const double n = kDraws;
  const double mean = sum / n;
  const double var = sum_sq / n - mean * mean;
  // SE(mean) = sqrt(1/12 / n); SE(var) = sqrt((mu4 - sigma^4) / n) = sqrt(1/180 / n).
  EXPECT_NEAR(mean, 0.5, 5 * std::sqrt(1.0 / 12 / n));
  EXPECT_NEAR(var, 1.0 / 12, 5 * std::sqrt(1.0 / 180 / n));
  EXPECT_LT(lo, 1e-4);  // P(min > 1e-4) = (1 - 1e-4)^n ~ 2e-9
  EXPECT_GT(hi, 1 - 1e-4);
}

TEST(RngStream, UniformRangeAndFloat) {
  RngStream rng(1, StreamPurpose::kTest, 1);
  double sum = 0;
  for (int i = 0; i < 20'000; ++i) {
    const double x = rng.Uniform(-3.0, 5.0);
    ASSERT_GE(x, -3.0);
    ASSERT_LT(x, 5.0);
    sum += x;
  }
  EXPECT_NEAR(sum / 20'000, 1.0, 5 * 8.0 / std::sqrt(12.0 * 20'000));

  for (int i = 0; i < 20'000; ++i) {
    const float f = rng.UniformFloat();
    ASSERT_GE(f, 0.0f);
    ASSERT_LT(f, 1.0f);
  }
  EXPECT_EQ(BitsToUnitDouble(0), 0.0);
  EXPECT_EQ(BitsToUnitDouble(~0ull), 1.0 - 0x1.0p-53);
  EXPECT_EQ(BitsToUnitDouble(uint64_t{1} << 63), 0.5);
  EXPECT_EQ(BitsToUnitFloat(0), 0.0f);
  EXPECT_EQ(BitsToUnitFloat(~0ull), 1.0f - 0x1.0p-24f);
  EXPECT_EQ(BitsToUnitFloat(uint64_t{1} << 63), 0.5f);
}

TEST(RngStream, NormalMomentsAndTails) {
  RngStream rng(99, StreamPurpose::kTest, 7);
  double sum = 0, sum_sq = 0, sum_cube = 0, pair_product = 0;
  int beyond2 = 0, beyond3 = 0;
  double previous = 0;
  for (int i = 0; i < kDraws; ++i) {
    const double z = rng.Normal();
    ASSERT_TRUE(std::isfinite(z));
    sum += z;
    sum_sq += z * z;
    sum_cube += z * z * z;
    beyond2 += std::abs(z) > 2 ? 1 : 0;
    beyond3 += std::abs(z) > 3 ? 1 : 0;
    if (i % 2 == 1) pair_product += previous * z;  // the two halves of one Box-Muller pair
    previous = z;
  }
  const double n = kDraws;
  const double mean = sum / n;
  EXPECT_NEAR(mean, 0.0, 5 / std::sqrt(n));
  EXPECT_NEAR(sum_sq / n - mean * mean, 1.0, 5 * std::sqrt(2 / n));  // Var(z^2) = 2
  EXPECT_NEAR(sum_cube / n, 0.0, 5 * std::sqrt(15 / n));             // Var(z^3) = 15
  EXPECT_NEAR(pair_product / (n / 2), 0.0, 5 / std::sqrt(n / 2));    // pairs uncorrelated
  const double p2 = 0.04550026389635842;  // P(|Z| > 2)
  const double p3 = 0.0026997960632601866;  // P(|Z| > 3)
  EXPECT_NEAR(beyond2 / n, p2, 5 * std::sqrt(p2 * (1 - p2) / n));
  EXPECT_NEAR(beyond3 / n, p3, 5 * std::sqrt(p3 * (1 - p3) / n));
}

// Pearson's chi-square statistic of observed bin counts against equal expected counts.
double ChiSquare(const std::vector<int64_t>& counts, int64_t total) {
  const double expected = static_cast<double>(total) / static_cast<double>(counts.size());
  double chi2 = 0;
  for (int64_t c : counts) chi2 += (static_cast<double>(c) - expected) *
                                   (static_cast<double>(c) - expected) / expected;
  return chi2;
}

TEST(RngStream, UniformIntSmallN) {
  RngStream rng(31337, StreamPurpose::kTest, 0);
  constexpr int kN = 7;
  std::vector<int64_t> counts(kN);
  for (int i = 0; i < 70'000; ++i) {
    const uint64_t v = rng.UniformInt(kN);
    ASSERT_LT(v, uint64_t{kN});
    ++counts[v];
  }
  // 6 degrees of freedom; P(chi2 > 38.26) = 1e-6.
  EXPECT_LT(ChiSquare(counts, 70'000), 38.26) << ::testing::PrintToString(counts);

  RngStream one(1, StreamPurpose::kTest, 0);
  for (int i = 0; i < 100; ++i) ASSERT_EQ(one.UniformInt(1), 0u);
}

TEST(RngStream, UniformIntHugeN) {
  // n = 2^63 + 1: about half of all 64-bit draws are rejected, so this exercises the rejection
  // loop; 2^64 mod n = 2^63 - 1 values of the 2^64 are rejected.
  const uint64_t n = (uint64_t{1} << 63) + 1;
  RngStream rng(8, StreamPurpose::kTest, 0);
  constexpr int kBins = 9;
  constexpr int kCount = 40'000;
  std::vector<int64_t> counts(kBins);
  for (int i = 0; i < kCount; ++i) {
    const uint64_t v = rng.UniformInt(n);
    ASSERT_LT(v, n);
    __extension__ typedef unsigned __int128 U128;
    ++counts[static_cast<size_t>(static_cast<U128>(v) * kBins / n)];
  }
  // 8 degrees of freedom; P(chi2 > 42.70) = 1e-6.
  EXPECT_LT(ChiSquare(counts, kCount), 42.70) << ::testing::PrintToString(counts);
  // Draws per value are geometric with success 1 - (2^63 - 1) / 2^64 ~ 1/2: mean 2, variance 2.
  const double words = static_cast<double>(WordsConsumed(rng));
  EXPECT_NEAR(words / kCount, 2.0, 5 * std::sqrt(2.0 / kCount));
}

TEST(RngStream, UniformIntNotModuloBiased) {
  // n = 3 * 2^62: "bits % n" would put 1/2 of the mass on [0, n/3) instead of 1/3.
  const uint64_t n = uint64_t{3} << 62;
  RngStream rng(12, StreamPurpose::kTest, 0);
  std::vector<int64_t> counts(3);
  constexpr int kCount = 30'000;
  for (int i = 0; i < kCount; ++i) {
    const uint64_t v = rng.UniformInt(n);
    ASSERT_LT(v, n);
    ++counts[v / (uint64_t{1} << 62)];
  }
  // 2 degrees of freedom; P(chi2 > 27.63) = 1e-6.
  EXPECT_LT(ChiSquare(counts, kCount), 27.63) << ::testing::PrintToString(counts);
}

TEST(RngStream, BernoulliFrequency) {
  RngStream rng(4, StreamPurpose::kTest, 0);
  for (double p : {0.3, 0.01, 0.5}) {
    int hits = 0;
    for (int i = 0; i < kDraws; ++i) hits += rng.Bernoulli(p) ? 1 : 0;
    EXPECT_NEAR(hits / static_cast<double>(kDraws), p, 5 * std::sqrt(p * (1 - p) / kDraws))
        << "p = " << p;
  }
  for (int i = 0; i < 1000; ++i) {
    ASSERT_FALSE(rng.Bernoulli(0.0));
    ASSERT_TRUE(rng.Bernoulli(1.0));
  }
}

}  // namespace
}  // namespace pbac::core
