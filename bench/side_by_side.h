// Side-by-side timing: a benchmark and its baseline measured in the same iteration, alternating
// which runs first, so that a shared machine's drifts and cache order hit both alike.
//
//   const auto [ours, floor] = bench::TimeSideBySide(iteration, [&] { Update(); },
//                                                    [&] { Floor(); });
#pragma once

#include <chrono>
#include <cstdint>
#include <utility>

namespace pbac::bench {

// Seconds taken by f().
template <typename F>
double Seconds(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// {seconds of ours(), seconds of baseline()}; ours runs first on even iterations.
template <typename Ours, typename Baseline>
std::pair<double, double> TimeSideBySide(int64_t iteration, Ours&& ours, Baseline&& baseline) {
  if (iteration % 2 == 0) {
    const double a = Seconds(ours);
    return {a, Seconds(baseline)};
  }
  const double b = Seconds(baseline);
  return {Seconds(ours), b};
}

}  // namespace pbac::bench
