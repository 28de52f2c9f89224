#include "agents/train/statistics.h"

#include <algorithm>

#include "core/error.h"

namespace pbac::train {

double InterquartileMean(std::span<const double> values) {
  if (values.empty()) return 0.0;
  std::vector<double> sorted(values.begin(), values.end());
  std::sort(sorted.begin(), sorted.end());
  const size_t cut = sorted.size() / 4;  // floor(0.25 n)
  double sum = 0;
  for (size_t i = cut; i < sorted.size() - cut; ++i) sum += sorted[i];
  return sum / static_cast<double>(sorted.size() - 2 * cut);
}

double NormalizedAreaUnderCurve(std::span<const double> x, std::span<const double> y) {
  PBAC_CHECK(x.size() == y.size(), "curve has {} x and {} y values", x.size(), y.size());
  if (x.empty()) return 0.0;
  if (x.size() == 1 || x.back() == x.front()) return y.front();
  double area = 0;
  for (size_t i = 1; i < x.size(); ++i) area += 0.5 * (y[i] + y[i - 1]) * (x[i] - x[i - 1]);
  return area / (x.back() - x.front());
}

}  // namespace pbac::train
