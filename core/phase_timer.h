// Wall-clock time per named phase of a loop, for profiling (pbac-bench, timing.jsonl).
//
//   enum Phase { kTarget, kLoss, kNumPhases };
//   constexpr std::array<const char*, kNumPhases> kNames = {"target", "loss"};
//   core::PhaseTimer timer(kNames);
//   core::PhaseTimer::Switch(&timer, kTarget);  // a null timer is allowed and costs nothing
//   ...
//   core::PhaseTimer::Switch(&timer, kLoss);    // ends "target", starts "loss"
//   core::PhaseTimer::Stop(&timer);
//
// Contract: at most one phase runs at a time; Switch ends the running phase (if any) and starts
// the next one, Stop ends it. seconds(i) and count(i) accumulate until Reset. The timer only
// reads the clock: it never changes what the timed code computes, and its figures are timing
// data (never written to the byte-identical metrics files). Not thread-safe: one timer per loop.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

namespace pbac::core {

class PhaseTimer {
 public:
  explicit PhaseTimer(std::span<const char* const> names)
      : names_(names.begin(), names.end()), seconds_(names.size()), counts_(names.size()) {}

  static void Switch(PhaseTimer* timer, int phase) {
    if (timer != nullptr) timer->SwitchTo(phase);
  }
  static void Stop(PhaseTimer* timer) {
    if (timer != nullptr) timer->SwitchTo(kNone);
  }

  int num_phases() const { return static_cast<int>(names_.size()); }
  std::string_view name(int phase) const { return names_[phase]; }
  double seconds(int phase) const { return seconds_[phase]; }
  int64_t count(int phase) const { return counts_[phase]; }
  double total_seconds() const {
    double total = 0;
    for (double s : seconds_) total += s;
    return total;
  }
  void Reset() {
    std::fill(seconds_.begin(), seconds_.end(), 0.0);
    std::fill(counts_.begin(), counts_.end(), 0);
    running_ = kNone;
  }

 private:
  using Clock = std::chrono::steady_clock;
  static constexpr int kNone = -1;

  void SwitchTo(int phase) {
    const Clock::time_point now = Clock::now();
    if (running_ != kNone) {
      seconds_[running_] += std::chrono::duration<double>(now - started_).count();
      ++counts_[running_];
    }
    running_ = phase;
    started_ = now;
  }

  std::vector<const char*> names_;
  std::vector<double> seconds_;
  std::vector<int64_t> counts_;
  int running_ = kNone;
  Clock::time_point started_;
};

}  // namespace pbac::core
