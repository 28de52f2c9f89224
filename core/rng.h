// Counter-based random streams (Random123 Philox4x64-10).
//
//   core::RngStream rng(seed, core::StreamPurpose::kEnvReset, env_index);
//   double noise = rng.Uniform(-0.005, 0.005);
//
// Every consumer of randomness owns its own stream, keyed by (seed, purpose, index): env i's reset
// noise, the replay sampler, each mask generator. A stream's output depends only on its key and
// how many numbers it has produced, never on which thread runs it or in which order other streams
// are used, so results do not depend on the thread count or scheduling.
//
// Streams are small value types (copyable, 80 bytes), not thread-safe: one stream, one user.
// Their complete state is a plain struct (RngStream::State) so checkpoints can save and restore it.
#pragma once

#include <array>
#include <cstdint>

namespace pbac::core {

// What a stream is used for. The value is part of the key: two purposes never share numbers.
// Append new purposes; never renumber (that would change every seeded result).
enum class StreamPurpose : uint32_t {
  kEnvReset = 1,        // index = env slot of a training VecEnv
  kEvalEnvReset = 2,    // index = env slot of an evaluation VecEnv
  kReplaySample = 3,    // index = 0
  kBootstrapMask = 4,   // index 0: masks drawn per update; 1: SUNRISE's insertion masks
  kPolicyNoise = 5,     // index = env slot or batch id
  kHeadSchedule = 6,    // index = env slot
  kParameterInit = 7,   // index = network id
  kTargetNoise = 8,     // index = network id; addressed by update index (target actions)
  kActorNoise = 9,      // index = network id; addressed by update index (actor-loss samples)
  kEvalNoise = 10,      // index = env slot of an evaluation VecEnv
  kTargetHead = 11,     // index = 0; head draws made per update (not per env)
  kWarmupActions = 12,  // index = env slot: uniform actions before learning starts
  kMemberDraw = 13,     // members drawn per update; index 0: REDQ's target subset, 1: DRND's
                        // predictor target
  kReportBootstrap = 14,  // pbac report's resamples; index = the interval's number in the report
  kMetaWorldLayout = 15,  // a Meta-World task's goal-hidden layout, drawn once per run seed;
                          // index = the task's number (metaworld-reach: 0,
                          // metaworld-drawer-close: 1, metaworld-drawer-open: 2)
  kTest = 1000,         // tests only
};

// The raw 256-bit key of a stream: (seed, purpose, index). index must be < 2^48.
struct StreamKey {
  uint64_t seed = 0;
  StreamPurpose purpose = StreamPurpose::kTest;
  uint64_t index = 0;
};

// Stateless access: the four 64-bit words of Philox at (key, counter). Use this where numbers are
// addressed by coordinates (e.g. a mask bit for (update, member, sample)) rather than drawn in
// sequence; the same coordinates always give the same words.
std::array<uint64_t, 4> RandomBlock(const StreamKey& key, const std::array<uint64_t, 4>& counter);

// Maps 64 random bits to a double in [0, 1) with 53 bits of precision.
inline double BitsToUnitDouble(uint64_t bits) {
  return static_cast<double>(bits >> 11) * 0x1.0p-53;
}
// Maps 64 random bits to a float in [0, 1) with 24 bits of precision.
inline float BitsToUnitFloat(uint64_t bits) {
  return static_cast<float>(bits >> 40) * 0x1.0p-24f;
}

class RngStream {
 public:
  // Everything that changes as the stream is used, for checkpoints.
  struct State {
    uint64_t block = 0;            // next Philox counter to evaluate
    std::array<uint64_t, 4> buffer{};  // words of the last evaluated block
    uint32_t used = 4;             // words of `buffer` already consumed (4 = empty)
    uint32_t has_spare_normal = 0; // Box-Muller produces two normals; the second waits here
    double spare_normal = 0.0;
  };

  RngStream(uint64_t seed, StreamPurpose purpose, uint64_t index);
  explicit RngStream(const StreamKey& key);

  uint64_t NextU64();
  double Uniform() { return BitsToUnitDouble(NextU64()); }     // [0, 1)
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }  // [lo, hi)
  float UniformFloat() { return BitsToUnitFloat(NextU64()); }  // [0, 1)
  uint64_t UniformInt(uint64_t n);  // uniform on [0, n), unbiased; n >= 1
  double Normal();                  // standard normal (Box-Muller)
  bool Bernoulli(double p) { return Uniform() < p; }

  const StreamKey& key() const { return key_; }
  const State& state() const { return state_; }
  void set_state(const State& state) { state_ = state; }

 private:
  StreamKey key_;
  State state_;
};

}  // namespace pbac::core
