// Side-by-side timing: a benchmark and its baseline measured in the same iteration, alternating
// which runs first, so that a shared machine's drifts and cache order hit both alike.
//
//   bench::SideBySide timing;
//   for (auto _ : state) state.SetIterationTime(timing.Time([&] { Update(); }, [&] { Floor(); }));
//   state.counters["ratio_to_floor"] = timing.OursMedian() / timing.BaselineMedian();
//
// Ratios come from the medians of the per-iteration times: on a shared VM a preempted iteration
// costs one of the two loops tens of microseconds, which moves a ratio of sums by several per
// cent on the cheap tasks but leaves the medians alone. Rates (steps/s, updates/s) use the sums.
#pragma once

#include <chrono>
#include <cstdint>
#include <vector>

#include "bench/measure.h"

namespace pbac::bench {

// Seconds taken by f().
template <typename F>
double Seconds(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

class SideBySide {
 public:
  // Times ours() and baseline() once each, ours first on even iterations; returns ours' seconds.
  template <typename Ours, typename Baseline>
  double Time(Ours&& ours, Baseline&& baseline) {
    double t_ours, t_baseline;
    if (ours_.size() % 2 == 0) {
      t_ours = Seconds(ours);
      t_baseline = Seconds(baseline);
    } else {
      t_baseline = Seconds(baseline);
      t_ours = Seconds(ours);
    }
    ours_.push_back(t_ours);
    baseline_.push_back(t_baseline);
    return t_ours;
  }

  int64_t iterations() const { return static_cast<int64_t>(ours_.size()); }
  double OursTotal() const { return Sum(ours_); }
  double BaselineTotal() const { return Sum(baseline_); }
  double OursMedian() const { return Median(ours_); }
  double BaselineMedian() const { return Median(baseline_); }

 private:
  static double Sum(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s;
  }

  std::vector<double> ours_, baseline_;
};

}  // namespace pbac::bench
