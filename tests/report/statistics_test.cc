// report/statistics.h against an independent computation: scipy.stats and numpy (Debian's
// python3-scipy) on fixed data, the bootstrap with the same resample indices; steps to solve on
// hand-made curves. The reference script is tests/report/scipy_reference.py.
#include "report/statistics.h"

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace pbac::report {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

const std::vector<std::vector<double>> kSamples = {
    {3.1, -2.0, 7.5, 0.25, 9.0, 1.5, 4.0, 4.0, -8.5, 2.0},  // n = 10: trim 2 each side
    {5.0, 1.0, 3.0, 2.0, 4.0},                              // n = 5: trim 1
    {10.0, 11.5, 9.25, 300.0, 10.5, 11.0, -50.0},           // outliers
    {1.0, 1.0, 1.0, 2.0},                                   // ties
    {42.0},
    {0.1, 0.4, 0.35, 0.8, 0.2, 0.9, 0.05, 0.6, 0.75, 0.3, 0.45}};
const std::vector<double> kQuantiles = {0, 2.5, 25, 50, 62.5, 97.5, 100};
// (a, b) for the t-tests: a clearly better, a slightly better, a worse, equal means.
const std::vector<std::pair<std::vector<double>, std::vector<double>>> kPairs = {
    {{510, 480, 630, 700, 555}, {300, 410, 250, 420, 390}},
    {{1.0, 2.1, 2.9, 4.2, 5.0, 6.1}, {1.1, 1.9, 3.0, 4.0, 4.9, 6.0}},
    {{-3.0, -1.0, 0.5, -2.5}, {2.0, 1.0, 3.5, 0.0}},
    {{1.0, 2.0, 3.0}, {3.0, 2.0, 1.0}}};

class StatisticsAgainstScipy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const fs::path dir = fs::temp_directory_path() / fmt::format("pbac_stats_{}", ::getpid());
    fs::create_directories(dir);
    Json in;
    in["samples"] = kSamples;
    in["quantiles"] = kQuantiles;
    in["pairs"] = Json::array();
    for (const auto& [a, b] : kPairs) in["pairs"].push_back({a, b});
    for (const auto& case_ : BootstrapCases()) {
      in["bootstrap"].push_back({{"per_task", case_}, {"indices", Indices(case_)}});
    }
    in["improvement"] = Json::array();
    for (const auto& [x, y] : ImprovementCases()) in["improvement"].push_back({x, y});
    in["profile_scores"] = {kSamples[5], kSamples[1]};
    in["taus"] = Taus();
    std::ofstream(dir / "in.json") << in.dump();
    const std::string command = fmt::format("{} {} {} {} 2>&1", PBAC_TEST_PYTHON, PBAC_SCIPY_REFERENCE,
                                            (dir / "in.json").string(), (dir / "out.json").string());
    const int rc = std::system(command.c_str());
    ASSERT_EQ(rc, 0) << "the scipy reference did not run (" << command
                     << "); install Debian's python3-scipy and python3-numpy";
    std::ifstream out(dir / "out.json");
    reference_ = new Json(Json::parse(out));
    fs::remove_all(dir);
  }
  static void TearDownTestSuite() { delete reference_; }

  static std::vector<std::vector<std::vector<double>>> BootstrapCases() {
    return {{kSamples[0]}, {kSamples[1], kSamples[2], {0.5, 0.7}}};
  }
  static ResampleIndices Indices(const std::vector<std::vector<double>>& per_task) {
    std::vector<size_t> sizes;
    for (const auto& t : per_task) sizes.push_back(t.size());
    return StratifiedResamples(sizes, 2000, 7, per_task.size());
  }
  static std::vector<std::pair<std::vector<std::vector<double>>, std::vector<std::vector<double>>>>
  ImprovementCases() {
    return {{{kSamples[0]}, {kSamples[1]}}, {{kSamples[3], kSamples[1]}, {{1.0, 1.5}, {3.0, 3.0, 6.0}}}};
  }
  static std::vector<double> Taus() { return {-1, 0, 0.3, 0.35, 0.5, 0.9, 2}; }

  static const Json& Ref() { return *reference_; }
  static Json* reference_;
};
Json* StatisticsAgainstScipy::reference_ = nullptr;

void ExpectClose(double got, double want, const std::string& what) {
  if (std::isnan(want)) {
    EXPECT_TRUE(std::isnan(got)) << what << ": got " << got << ", scipy NaN";
    return;
  }
  EXPECT_NEAR(got, want, 1e-9 * std::max(1.0, std::abs(want))) << what;
}

TEST_F(StatisticsAgainstScipy, IqmIsTrimMeanAndPercentilesAreNumpys) {
  for (size_t i = 0; i < kSamples.size(); ++i) {
    ExpectClose(Iqm(kSamples[i]), Ref()["iqm"][i].get<double>(), fmt::format("iqm of sample {}", i));
    for (size_t q = 0; q < kQuantiles.size(); ++q) {
      ExpectClose(Percentile(kSamples[i], kQuantiles[q]), Ref()["percentile"][i][q].get<double>(),
                  fmt::format("percentile {} of sample {}", kQuantiles[q], i));
    }
  }
}

TEST_F(StatisticsAgainstScipy, OneSidedTTestsMatchScipy) {
  for (size_t i = 0; i < kPairs.size(); ++i) {
    const auto& [a, b] = kPairs[i];
    const TTest paired = PairedTTestGreater(a, b);
    ExpectClose(paired.t, Ref()["paired"][i][0].get<double>(), fmt::format("paired t, pair {}", i));
    ExpectClose(paired.p, Ref()["paired"][i][1].get<double>(), fmt::format("paired p, pair {}", i));
    const TTest welch = WelchTTestGreater(a, b);
    ExpectClose(welch.t, Ref()["welch"][i][0].get<double>(), fmt::format("welch t, pair {}", i));
    ExpectClose(welch.p, Ref()["welch"][i][1].get<double>(), fmt::format("welch p, pair {}", i));
  }
  EXPECT_LT(PairedTTestGreater(kPairs[0].first, kPairs[0].second).p, 0.05);
  EXPECT_GT(PairedTTestGreater(kPairs[2].first, kPairs[2].second).p, 0.5);
  EXPECT_TRUE(std::isnan(PairedTTestGreater(std::vector<double>{1.0}, std::vector<double>{0.0}).p));
}

TEST_F(StatisticsAgainstScipy, StratifiedBootstrapWithTheSameIndices) {
  const auto cases = BootstrapCases();
  for (size_t i = 0; i < cases.size(); ++i) {
    const Interval ci = BootstrapInterval(cases[i], Indices(cases[i]), [](const auto& s) { return PooledIqm(s); });
    ExpectClose(ci.lo, Ref()["bootstrap"][i][0].get<double>(), fmt::format("bootstrap lo, case {}", i));
    ExpectClose(ci.hi, Ref()["bootstrap"][i][1].get<double>(), fmt::format("bootstrap hi, case {}", i));
    EXPECT_LT(ci.lo, ci.hi);
  }
}

TEST_F(StatisticsAgainstScipy, ProbabilityOfImprovementIsTheNormalisedMannWhitneyU) {
  const auto cases = ImprovementCases();
  for (size_t i = 0; i < cases.size(); ++i) {
    ExpectClose(ProbabilityOfImprovement(cases[i].first, cases[i].second),
                Ref()["improvement"][i].get<double>(), fmt::format("improvement, case {}", i));
  }
}

TEST_F(StatisticsAgainstScipy, PerformanceProfileCountsScoresAboveTau) {
  const std::vector<std::vector<double>> scores = {kSamples[5], kSamples[1]};
  for (size_t i = 0; i < scores.size(); ++i) {
    const std::vector<double> got = PerformanceProfile(scores[i], Taus());
    for (size_t t = 0; t < got.size(); ++t) {
      ExpectClose(got[t], Ref()["profile"][i][t].get<double>(), fmt::format("profile {}, tau {}", i, t));
    }
  }
}

TEST(Bootstrap, ResamplesAreReproducibleAndStratified) {
  const std::vector<size_t> sizes = {3, 8};
  const ResampleIndices a = StratifiedResamples(sizes, 50, 1, 0);
  EXPECT_EQ(a, StratifiedResamples(sizes, 50, 1, 0));
  EXPECT_NE(a, StratifiedResamples(sizes, 50, 1, 1));
  EXPECT_NE(a, StratifiedResamples(sizes, 50, 2, 0));
  for (const auto& rep : a) {
    ASSERT_EQ(rep.size(), 2u);
    EXPECT_EQ(rep[0].size(), 3u);
    EXPECT_EQ(rep[1].size(), 8u);
    for (uint32_t i : rep[0]) EXPECT_LT(i, 3u);
    for (uint32_t i : rep[1]) EXPECT_LT(i, 8u);
  }
}

TEST(StepsToSolve, FirstOfTwoConsecutiveEvaluationsAtOrAboveTheThreshold) {
  const std::vector<double> x = {0, 1000, 2000, 3000, 4000, 5000};
  EXPECT_EQ(StepsToSolve(x, std::vector<double>{0, 900, 100, 800, 850, 900}, 800), 3000);
  EXPECT_EQ(StepsToSolve(x, std::vector<double>{0, 800, 800, 0, 0, 0}, 800), 1000);  // at = counts
  EXPECT_EQ(StepsToSolve(x, std::vector<double>{0, 900, 0, 900, 0, 900}, 800), -1);  // never twice
  EXPECT_EQ(StepsToSolve(x, std::vector<double>{0, 0, 0, 0, 0, 900}, 800), -1);      // last alone
  EXPECT_EQ(StepsToSolve(x, std::vector<double>{-150, -120, -300, -199, -200, -100}, -200), 0);
  EXPECT_EQ(StepsToSolve(std::vector<double>{}, std::vector<double>{}, 1), -1);
}

}  // namespace
}  // namespace pbac::report
