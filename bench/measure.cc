#include "bench/measure.h"

#include <algorithm>
#include <cmath>

#include "core/config.h"

namespace pbac::bench {

void MeasureOptions::Validate() const {
  core::RequireConfig(repetitions >= 1, "--repetitions", repetitions, "an integer >= 1");
  core::RequireConfig(min_time_s >= 0 && std::isfinite(min_time_s), "--min-time", min_time_s,
                      "a finite number of seconds >= 0");
  core::RequireConfig(warmup_s >= 0 && std::isfinite(warmup_s), "--warmup", warmup_s,
                      "a finite number of seconds >= 0");
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t mid = v.size() / 2;
  return v.size() % 2 == 1 ? v[mid] : (v[mid - 1] + v[mid]) / 2;
}

Stat Summarize(std::vector<double> samples) {
  if (samples.empty()) return {};
  const auto [lo, hi] = std::minmax_element(samples.begin(), samples.end());
  return {Median(samples), *lo, *hi};
}

nlohmann::json ToJson(const Stat& s) {
  return {{"median", s.median}, {"min", s.min}, {"max", s.max}};
}

}  // namespace pbac::bench
