#include "core/rng.h"

#include <cmath>
#include <numbers>

#include <Random123/philox.h>

#include "core/error.h"

namespace pbac::core {
namespace {

__extension__ typedef unsigned __int128 Uint128;

constexpr uint64_t kMaxIndex = uint64_t{1} << 48;

r123::Philox4x64::key_type PhiloxKey(const StreamKey& key) {
  r123::Philox4x64::key_type k = {{key.seed, (uint64_t{static_cast<uint32_t>(key.purpose)} << 48) |
                                                 key.index}};
  return k;
}

}  // namespace

std::array<uint64_t, 4> RandomBlock(const StreamKey& key, const std::array<uint64_t, 4>& counter) {
  r123::Philox4x64 philox;
  r123::Philox4x64::ctr_type c = {{counter[0], counter[1], counter[2], counter[3]}};
  const r123::Philox4x64::ctr_type r = philox(c, PhiloxKey(key));
  return {r[0], r[1], r[2], r[3]};
}

RngStream::RngStream(uint64_t seed, StreamPurpose purpose, uint64_t index)
    : RngStream(StreamKey{seed, purpose, index}) {}

RngStream::RngStream(const StreamKey& key) : key_(key) {
  PBAC_CHECK(key.index < kMaxIndex, "stream index {} is >= 2^48", key.index);
}

uint64_t RngStream::NextU64() {
  if (state_.used == 4) {
    state_.buffer = RandomBlock(key_, {state_.block, 0, 0, 0});
    ++state_.block;
    state_.used = 0;
  }
  return state_.buffer[state_.used++];
}

uint64_t RngStream::UniformInt(uint64_t n) {
  PBAC_DCHECK(n >= 1, "UniformInt needs n >= 1");
  // Lemire's multiply-and-reject: unbiased, usually one draw.
  Uint128 product = static_cast<Uint128>(NextU64()) * n;
  uint64_t low = static_cast<uint64_t>(product);
  if (low < n) {
    const uint64_t threshold = (0 - n) % n;
    while (low < threshold) {
      product = static_cast<Uint128>(NextU64()) * n;
      low = static_cast<uint64_t>(product);
    }
  }
  return static_cast<uint64_t>(product >> 64);
}

double RngStream::Normal() {
  if (state_.has_spare_normal) {
    state_.has_spare_normal = 0;
    return state_.spare_normal;
  }
  // u1 in (0, 1] so the log is finite; u2 in [0, 1).
  const double u1 = static_cast<double>((NextU64() >> 11) + 1) * 0x1.0p-53;
  const double u2 = Uniform();
  const double radius = std::sqrt(-2.0 * std::log(u1));
  const double angle = 2.0 * std::numbers::pi * u2;
  state_.spare_normal = radius * std::sin(angle);
  state_.has_spare_normal = 1;
  return radius * std::cos(angle);
}

}  // namespace pbac::core
