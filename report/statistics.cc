#include "report/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <boost/math/distributions/students_t.hpp>

#include "agents/train/statistics.h"
#include "core/error.h"
#include "core/rng.h"

namespace pbac::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Variance(std::span<const double> x) {
  const double m = Mean(x);
  double ss = 0;
  for (double v : x) ss += (v - m) * (v - m);
  return ss / static_cast<double>(x.size() - 1);
}

// P(T > t) for Student's t with df degrees of freedom; the limits for infinite t.
double UpperTail(double t, double df) {
  if (std::isnan(t) || std::isnan(df)) return kNaN;
  if (std::isinf(t)) return t > 0 ? 0.0 : 1.0;
  const boost::math::students_t_distribution<double> dist(df);
  return boost::math::cdf(boost::math::complement(dist, t));
}

}  // namespace

double Mean(std::span<const double> x) {
  if (x.empty()) return kNaN;
  return std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
}

double SampleStd(std::span<const double> x) {
  return x.size() < 2 ? kNaN : std::sqrt(Variance(x));
}

double Iqm(std::span<const double> x) { return x.empty() ? kNaN : train::InterquartileMean(x); }

double Percentile(std::vector<double> x, double q) {
  PBAC_CHECK(!x.empty() && q >= 0 && q <= 100, "percentile {} of {} values", q, x.size());
  std::sort(x.begin(), x.end());
  const double rank = q / 100.0 * static_cast<double>(x.size() - 1);
  const auto below = static_cast<size_t>(std::floor(rank));
  const size_t above = std::min(below + 1, x.size() - 1);
  return x[below] + (rank - static_cast<double>(below)) * (x[above] - x[below]);
}

ResampleIndices StratifiedResamples(std::span<const size_t> sizes, int reps, uint64_t seed,
                                    uint64_t index) {
  core::RngStream rng(seed, core::StreamPurpose::kReportBootstrap, index);
  ResampleIndices out(static_cast<size_t>(reps));
  for (auto& rep : out) {
    rep.resize(sizes.size());
    for (size_t task = 0; task < sizes.size(); ++task) {
      rep[task].resize(sizes[task]);
      for (uint32_t& i : rep[task]) i = static_cast<uint32_t>(rng.UniformInt(sizes[task]));
    }
  }
  return out;
}

Interval BootstrapInterval(const std::vector<std::vector<double>>& per_task,
                           const ResampleIndices& resamples, const Statistic& statistic,
                           double confidence) {
  PBAC_CHECK(!resamples.empty(), "a bootstrap needs resamples");
  std::vector<double> values;
  values.reserve(resamples.size());
  std::vector<std::vector<double>> sample(per_task.size());
  for (const auto& rep : resamples) {
    PBAC_CHECK(rep.size() == per_task.size(), "resample of {} tasks for {}", rep.size(), per_task.size());
    for (size_t task = 0; task < per_task.size(); ++task) {
      sample[task].resize(rep[task].size());
      for (size_t i = 0; i < rep[task].size(); ++i) sample[task][i] = per_task[task][rep[task][i]];
    }
    values.push_back(statistic(sample));
  }
  const double tail = 100.0 * (1.0 - confidence) / 2.0;
  return {Percentile(values, tail), Percentile(values, 100.0 - tail)};
}

double PooledIqm(const std::vector<std::vector<double>>& per_task) {
  std::vector<double> pooled;
  for (const auto& t : per_task) pooled.insert(pooled.end(), t.begin(), t.end());
  return Iqm(pooled);
}

double ProbabilityOfImprovement(const std::vector<std::vector<double>>& x_per_task,
                                const std::vector<std::vector<double>>& y_per_task) {
  PBAC_CHECK(x_per_task.size() == y_per_task.size() && !x_per_task.empty(),
             "probability of improvement over {} and {} tasks", x_per_task.size(), y_per_task.size());
  double sum = 0;
  for (size_t task = 0; task < x_per_task.size(); ++task) {
    const auto& x = x_per_task[task];
    const auto& y = y_per_task[task];
    double wins = 0;
    for (double a : x) {
      for (double b : y) wins += a > b ? 1.0 : (a == b ? 0.5 : 0.0);
    }
    sum += wins / static_cast<double>(x.size() * y.size());
  }
  return sum / static_cast<double>(x_per_task.size());
}

TTest PairedTTestGreater(std::span<const double> a, std::span<const double> b) {
  PBAC_CHECK(a.size() == b.size(), "paired t-test of {} and {} values", a.size(), b.size());
  TTest r;
  r.n = static_cast<int>(a.size());
  if (a.size() < 2) return {kNaN, kNaN, kNaN, r.n};
  std::vector<double> d(a.size());
  for (size_t i = 0; i < a.size(); ++i) d[i] = a[i] - b[i];
  r.df = static_cast<double>(d.size() - 1);
  const double se = std::sqrt(Variance(d) / static_cast<double>(d.size()));
  r.t = Mean(d) / se;  // 0 / 0 = NaN (identical samples), x / 0 = +-inf, as scipy
  r.p = UpperTail(r.t, r.df);
  return r;
}

TTest WelchTTestGreater(std::span<const double> a, std::span<const double> b) {
  TTest r;
  r.n = static_cast<int>(a.size() + b.size());
  if (a.size() < 2 || b.size() < 2) return {kNaN, kNaN, kNaN, r.n};
  const double va = Variance(a) / static_cast<double>(a.size());
  const double vb = Variance(b) / static_cast<double>(b.size());
  r.t = (Mean(a) - Mean(b)) / std::sqrt(va + vb);
  r.df = (va + vb) * (va + vb) /
         (va * va / static_cast<double>(a.size() - 1) + vb * vb / static_cast<double>(b.size() - 1));
  r.p = UpperTail(r.t, r.df);
  return r;
}

std::vector<double> PerformanceProfile(std::span<const double> scores, std::span<const double> taus) {
  std::vector<double> out;
  out.reserve(taus.size());
  for (double tau : taus) {
    const auto above = std::count_if(scores.begin(), scores.end(), [&](double s) { return s > tau; });
    out.push_back(scores.empty() ? kNaN : static_cast<double>(above) / static_cast<double>(scores.size()));
  }
  return out;
}

double StepsToSolve(std::span<const double> x, std::span<const double> y, double threshold) {
  PBAC_CHECK(x.size() == y.size(), "curve of {} x and {} y", x.size(), y.size());
  for (size_t i = 0; i + 1 < y.size(); ++i) {
    if (y[i] >= threshold && y[i + 1] >= threshold) return x[i];
  }
  return -1;
}

}  // namespace pbac::report
