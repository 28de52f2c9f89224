// What every pbac-bench measurement shares: warm-up, repetitions, and median / min / max.
//
// A measurement runs its warm-up (at least one iteration and at least warmup_s seconds, untimed),
// then `repetitions` repetitions; each repetition times iterations (side by side with its
// baseline, bench::SideBySide) for at least min_time_s seconds and at least 3 iterations, and
// turns the per-iteration medians into one rate and one ratio. The reported figure is the
// median of the repetitions' rates, with their min and max. Rates and ratios come from
// per-iteration medians, so a preempted iteration on a shared machine moves neither.
#pragma once

#include <chrono>
#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

namespace pbac::bench {

struct MeasureOptions {
  int repetitions = 5;
  double min_time_s = 0.5;  // per repetition
  double warmup_s = 0.2;

  void Validate() const;  // throws core::Error(kUsage) naming the flag
};

// Median, min and max of repeated measurements.
struct Stat {
  double median = 0, min = 0, max = 0;
};
Stat Summarize(std::vector<double> samples);
// {"median": ..., "min": ..., "max": ...}
nlohmann::json ToJson(const Stat& stat);
// Median of a sample (0 for none); the mean of the two middle values for an even count.
double Median(std::vector<double> samples);

// Calls iteration() until at least `seconds` passed and it ran at least min_iterations times.
template <typename F>
int64_t RunFor(double seconds, int64_t min_iterations, F&& iteration) {
  const auto start = std::chrono::steady_clock::now();
  int64_t n = 0;
  while (n < min_iterations ||
         std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() <
             seconds) {
    iteration();
    ++n;
  }
  return n;
}

}  // namespace pbac::bench
