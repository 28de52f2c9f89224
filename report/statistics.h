// The statistics `pbac report` compares algorithms with, as the deep-RL evaluation literature
// computes them (rliable; Agarwal et al. 2021) and as the PBAC paper reports them (paired
// one-sided t-tests over the same seeds).
//
// Conventions, each matched by a test against Debian's python3-scipy / numpy:
// - IQM = scipy.stats.trim_mean(x, 0.25); sample standard deviation with ddof = 1.
// - Percentiles use numpy's default (linear interpolation between order statistics).
// - Bootstrap intervals are stratified percentile intervals (rliable's default): each resample
//   draws, for every task separately, as many runs as the task has, with replacement; the
//   statistic is computed on the pooled resample. Resample indices come from one Philox stream
//   (seed, kReportBootstrap, index), so an interval is reproducible from its seed and index.
// - t-tests are one-sided with alternative "greater" (the first sample's mean is larger):
//   paired = scipy.stats.ttest_rel(a, b, alternative='greater'), Welch =
//   scipy.stats.ttest_ind(a, b, equal_var=False, alternative='greater'). The Student t tail is
//   Boost.Math's (libboost-dev). Degenerate samples give NaN as scipy does (n < 2, zero variance
//   with zero mean difference).
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace pbac::report {

double Mean(std::span<const double> x);
double SampleStd(std::span<const double> x);  // ddof = 1; NaN for n < 2
double Iqm(std::span<const double> x);        // scipy.stats.trim_mean(x, 0.25); NaN when empty
double Percentile(std::vector<double> x, double q);  // numpy.percentile(x, q), q in [0, 100]

struct Interval {
  double lo = 0, hi = 0;
};

// The resample indices of a stratified bootstrap: [rep][task][i] in [0, sizes[task]).
using ResampleIndices = std::vector<std::vector<std::vector<uint32_t>>>;
ResampleIndices StratifiedResamples(std::span<const size_t> sizes, int reps, uint64_t seed,
                                    uint64_t index);

// The statistic of one (resampled) set of scores per task.
using Statistic = std::function<double(const std::vector<std::vector<double>>& per_task)>;

// The (100 - alpha·100) % percentile interval of `statistic` over the resamples.
Interval BootstrapInterval(const std::vector<std::vector<double>>& per_task,
                           const ResampleIndices& resamples, const Statistic& statistic,
                           double confidence = 0.95);

// IQM of the pooled scores of every task (rliable's aggregate IQM).
double PooledIqm(const std::vector<std::vector<double>>& per_task);

// Probability of improvement P(X > Y) (ties count 1/2), averaged over tasks (rliable's
// probability_of_improvement: the Mann-Whitney U statistic / (n m) per task).
double ProbabilityOfImprovement(const std::vector<std::vector<double>>& x_per_task,
                                const std::vector<std::vector<double>>& y_per_task);

struct TTest {
  double t = 0, df = 0, p = 0;  // one-sided p-value (alternative: a > b)
  int n = 0;                    // pairs (paired) or the sum of both sizes (Welch)
};
TTest PairedTTestGreater(std::span<const double> a, std::span<const double> b);
TTest WelchTTestGreater(std::span<const double> a, std::span<const double> b);

// The fraction of `scores` strictly above each tau (a performance profile).
std::vector<double> PerformanceProfile(std::span<const double> scores, std::span<const double> taus);

// The first x[i] with y[i] >= threshold and y[i + 1] >= threshold (the return stays at or above
// the threshold for two consecutive evaluations); -1 when there is none.
double StepsToSolve(std::span<const double> x, std::span<const double> y, double threshold);

}  // namespace pbac::report
