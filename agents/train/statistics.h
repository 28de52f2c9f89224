// Summary statistics of returns, as the RL literature computes them.
#pragma once

#include <span>
#include <vector>

namespace pbac::train {

// Interquartile mean = scipy.stats.trim_mean(x, 0.25): sort, drop floor(0.25·n) values at each
// end, average the rest. Empty input: 0.
double InterquartileMean(std::span<const double> values);

// Area under a learning curve normalised by its step span: the trapezoid integral of y over x
// divided by (x_last − x_first), i.e. the curve's average height (0 for fewer than 2 points;
// the single value for one point). x must be non-decreasing.
double NormalizedAreaUnderCurve(std::span<const double> x, std::span<const double> y);

}  // namespace pbac::train
