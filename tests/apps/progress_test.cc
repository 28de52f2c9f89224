// pbac train's progress display (apps/pbac/progress.h) on simulated time: the rate of the
// current phase over a moving window, never "0 steps/s" or "ETA 0" before a rate is known, no
// overflow at INT64_MAX, the lines' cadence, and `pbac sweep` reading the lines back.
#include "apps/pbac/progress.h"

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "run/sweep_state.h"

namespace pbac::app {
namespace {

// EXPECT_THAT(text, HasSubstr(part)) without gmock.
#define EXPECT_HAS(text, part)                                                        \
  do {                                                                                \
    const std::string text_ = (text);                                                 \
    EXPECT_NE(text_.find(part), std::string::npos) << "'" << text_ << "' lacks '" << (part) << "'"; \
  } while (0)

// No "0 steps/s" (with any number of zeros and no other digit) and no "ETA 0:00:00" / "ETA 0 s".
void ExpectNoZeroRate(const std::string& line) {
  EXPECT_EQ(line.find(" 0 steps/s"), std::string::npos) << line;
  EXPECT_EQ(line.find("[ 0 steps/s"), std::string::npos) << line;
  EXPECT_EQ(line.find("ETA 0:00:00"), std::string::npos) << line;
  EXPECT_EQ(line.find("ETA 0 "), std::string::npos) << line;
}

// Steps at a constant `rate` from (t, step) for `seconds`, a sample every 0.1 s.
void Advance(ProgressMeter& m, double& t, int64_t& step, double rate, double seconds) {
  const int n = static_cast<int>(seconds * 10 + 0.5);
  for (int i = 0; i < n; ++i) {
    t += 0.1;
    step += static_cast<int64_t>(rate * 0.1 + 0.5);
    m.Sample(t, step);
  }
}

TEST(ProgressMeter, WarmupThenLearningGivesTheLearningRateNotTheAverageFromStart) {
  ProgressMeter m({.total_steps = 1'000'000, .warmup_steps = 10'000});
  double t = 0;
  int64_t step = 0;
  m.Sample(t, step);
  Advance(m, t, step, 10'000, 1.0);  // warm-up: uniform random actions, fast
  ASSERT_EQ(step, 10'000);
  EXPECT_EQ(m.phase(), ProgressPhase::kLearning);
  Advance(m, t, step, 100, 10.0);  // learning: an update per step, slow
  // From the start: 11000 steps in 11 s = 1000 steps/s; the learning phase's: 100.
  ASSERT_TRUE(m.StepsPerSecond().has_value());
  EXPECT_NEAR(*m.StepsPerSecond(), 100, 1);
  ASSERT_TRUE(m.EtaSeconds().has_value());
  EXPECT_NEAR(*m.EtaSeconds(), (1'000'000 - 11'000) / 100.0, 100);
  const std::string line = m.Line();
  EXPECT_HAS(line, "step 11000/1000000 (1%), 100 steps/s, learning, ETA 2:44:5");
  EXPECT_HAS(m.Bar(10), "[..........] 11000/1000000 steps  learning  100 steps/s");
}

TEST(ProgressMeter, NoZeroRateOrEtaBeforeARateIsKnown) {
  ProgressMeter m({.total_steps = 100'000, .warmup_steps = 1'000});
  EXPECT_FALSE(m.StepsPerSecond().has_value());
  EXPECT_FALSE(m.EtaSeconds().has_value());
  EXPECT_EQ(m.Line(), "step 0/100000 (0%), -- steps/s, warm-up, ETA --");
  m.Sample(0, 0);
  m.Sample(0.5, 200);  // half a second: too short for a rate
  EXPECT_EQ(m.Line(), "step 200/100000 (0%), -- steps/s, warm-up, ETA --");
  m.Sample(1.0, 400);
  // The warm-up's rate is known, but it says nothing of learning's: no ETA yet.
  ASSERT_TRUE(m.StepsPerSecond().has_value());
  EXPECT_NEAR(*m.StepsPerSecond(), 400, 1e-9);
  EXPECT_FALSE(m.EtaSeconds().has_value());
  EXPECT_EQ(m.Line(), "step 400/100000 (0%), 400 steps/s, warm-up, ETA --");
  m.Sample(2.5, 1'000);  // learning starts: its rate is not known yet
  EXPECT_EQ(m.phase(), ProgressPhase::kLearning);
  EXPECT_FALSE(m.StepsPerSecond().has_value());
  EXPECT_EQ(m.Line(), "step 1000/100000 (1%), -- steps/s, learning, ETA --");
  ExpectNoZeroRate(m.Bar());
  // Steps that do not advance give no rate (not 0 steps/s, not an ETA of 0 or infinity).
  m.Sample(5, 1'000);
  EXPECT_FALSE(m.StepsPerSecond().has_value());
  ExpectNoZeroRate(m.Line());
  // A slow rate is printed with its digits, not rounded to 0.
  m.Sample(9, 1'001);
  EXPECT_HAS(m.Line(), ", 0.15 steps/s, learning, ETA 178:44:5");
}

TEST(ProgressMeter, Int64MaxTotalDoesNotOverflow) {
  constexpr int64_t kMax = std::numeric_limits<int64_t>::max();
  ProgressMeter m({.total_steps = kMax, .warmup_steps = 0, .eval_every = 1});
  m.Sample(0, 0);
  m.BeginEvaluation(0, 0);
  m.EndEvaluation(2, 0, -5);  // evaluations counted in the ETA: kMax of them
  m.Sample(12, 10'000'000);
  ASSERT_TRUE(m.EtaSeconds().has_value());
  EXPECT_GT(*m.EtaSeconds(), 1e12);
  EXPECT_EQ(m.Line(),
            "step 10000000/9223372036854775807 (0%), 1000000 steps/s, learning, ETA >999 h, "
            "last eval -5.0");
  // Near and at the end: no overflow in the steps left, the evaluations left or the percentage.
  m.Sample(13, kMax - 1);
  EXPECT_HAS(m.Line(), "step 9223372036854775806/9223372036854775807 (99%)");
  m.Sample(14, kMax);
  EXPECT_HAS(m.Line(), "step 9223372036854775807/9223372036854775807 (100%)");
  EXPECT_HAS(m.Bar(4), "[####] 9223372036854775807/9223372036854775807 steps");
  EXPECT_EQ(FormatEta(1e300), ">999 h");
  EXPECT_EQ(FormatEta(std::numeric_limits<double>::infinity()), "--");
  EXPECT_EQ(FormatEta(std::numeric_limits<double>::quiet_NaN()), "--");
  EXPECT_EQ(FormatEta(-1), "--");
  EXPECT_EQ(FormatEta(0), "0:00:00");
  EXPECT_EQ(FormatEta(59.6), "0:01:00");
  EXPECT_EQ(FormatEta(3661), "1:01:01");
  EXPECT_EQ(FormatEta(1000.0 * 3600 - 1), "999:59:59");
  EXPECT_EQ(FormatEta(1000.0 * 3600 - 0.4), ">999 h");  // rounds to 1000 h
}

TEST(ProgressMeter, TheWindowForgetsOldRates) {
  ProgressMeter m({.total_steps = 10'000'000, .warmup_steps = 0, .window_s = 20});
  double t = 0;
  int64_t step = 0;
  m.Sample(t, step);
  Advance(m, t, step, 100, 60);
  ASSERT_TRUE(m.StepsPerSecond().has_value());
  EXPECT_NEAR(*m.StepsPerSecond(), 100, 1);
  Advance(m, t, step, 1000, 10);  // half a window: between the two
  EXPECT_GT(*m.StepsPerSecond(), 300);
  EXPECT_LT(*m.StepsPerSecond(), 800);
  Advance(m, t, step, 1000, 20);  // a whole window later only the new rate is left
  EXPECT_NEAR(*m.StepsPerSecond(), 1000, 1);
  EXPECT_NEAR(*m.EtaSeconds(), (10'000'000.0 - static_cast<double>(step)) / 1000, 1);
}

TEST(ProgressMeter, EvaluationIsAPhaseLeftOutOfTheRateAndCountedInTheEta) {
  ProgressMeter m({.total_steps = 20'000, .warmup_steps = 0, .eval_every = 5'000});
  double t = 0;
  int64_t step = 0;
  m.BeginEvaluation(t, step);  // the evaluation at step 0
  EXPECT_EQ(m.phase(), ProgressPhase::kEvaluation);
  EXPECT_EQ(m.Line(), "step 0/20000 (0%), -- steps/s, evaluation, ETA --");
  t = 4;
  m.EndEvaluation(t, step, 12.5);
  EXPECT_EQ(m.phase(), ProgressPhase::kLearning);
  Advance(m, t, step, 500, 10);  // step 5000: the next evaluation
  m.BeginEvaluation(t, step);
  // While it runs: the learning rate stays (sweeps add it up), the phase says evaluation.
  EXPECT_EQ(m.Line(), "step 5000/20000 (25%), 500 steps/s, evaluation, ETA 0:00:42, last eval 12.5");
  t += 6;
  m.EndEvaluation(t, step, 20);
  Advance(m, t, step, 500, 2);
  // The 6 s of evaluation are not in the rate; the ETA is 14000 steps at 500 steps/s plus the
  // evaluations at 10000, 15000 and the final one at 5 s each (the mean of 4 s and 6 s).
  EXPECT_NEAR(*m.StepsPerSecond(), 500, 1e-6);
  EXPECT_NEAR(*m.EtaSeconds(), 14'000 / 500.0 + 3 * 5.0, 1e-6);
  EXPECT_EQ(m.Line(), "step 6000/20000 (30%), 500 steps/s, learning, ETA 0:00:43, last eval 20.0");
}

// A sink on simulated time that records what it writes.
struct FakeIo {
  double now = 100;
  std::vector<std::string> writes;
  ProgressSink::Io Io(bool terminal) {
    return {.terminal = terminal,
            .now_s = [this] { return now; },
            .write = [this](const std::string& s) { writes.push_back(s); }};
  }
};

TEST(ProgressSink, PlainLinesAtEachEvaluationAndEveryLineEverySeconds) {
  FakeIo io;
  ProgressSink sink({.total_steps = 10'000, .warmup_steps = 1'000, .eval_every = 5'000}, true,
                    30, io.Io(false));
  sink.OnEvalStart(0);
  io.now += 1;
  sink.OnEval({0, {1.0, 3.0}, {10, 10}});
  ASSERT_EQ(io.writes.size(), 2u);
  EXPECT_EQ(io.writes[0], "step 0/10000 (0%), -- steps/s, evaluation, ETA --\n");
  EXPECT_EQ(io.writes[1], "step 0/10000 (0%), -- steps/s, warm-up, ETA --, last eval 2.0\n");
  for (int i = 1; i <= 100; ++i) {  // 1 s per 100 steps: a line after 30 s, not before
    io.now += 1;
    sink.OnUpdate(100 * i, i, {});
  }
  ASSERT_EQ(io.writes.size(), 5u);  // at 30, 60 and 90 s
  EXPECT_EQ(io.writes[2], "step 3000/10000 (30%), 100 steps/s, learning, ETA 0:01:12, last eval 2.0\n");
  sink.Finish();
  EXPECT_EQ(io.writes.size(), 5u);  // nothing to end on a log file
}

TEST(ProgressSink, TerminalBarAtMostFiveTimesASecond) {
  FakeIo io;
  ProgressSink sink({.total_steps = 10'000}, true, 30, io.Io(true));
  for (int i = 1; i <= 100; ++i) {  // 1 s of updates every 0.01 s
    io.now += 0.01;
    sink.OnUpdate(i, i, {});
  }
  EXPECT_EQ(io.writes.size(), 5u);  // 1 s: at 0.01 s, then every 0.2 s
  EXPECT_EQ(io.writes[0].front(), '\r');
  sink.OnEvalStart(100);  // an evaluation is always drawn
  EXPECT_HAS(io.writes.back(), "steps  evaluation  ");
  sink.Finish();
  EXPECT_EQ(io.writes.back(), "\n");
  // Disabled: nothing at all.
  FakeIo quiet;
  ProgressSink off({.total_steps = 10}, false, 30, quiet.Io(true));
  off.OnUpdate(1, 1, {});
  off.OnEvalStart(1);
  off.Finish();
  EXPECT_TRUE(quiet.writes.empty());
}

// `pbac sweep` reads the last "step N/M" line of a run's log: the lines above, known rate or not.
TEST(ProgressSink, SweepReadsTheLinesBack) {
  const std::filesystem::path log =
      std::filesystem::temp_directory_path() / fmt::format("progress_test_{}.log", getpid());
  const auto tail_of = [&](const std::string& text) {
    std::ofstream(log) << text;
    return run::ReadLogTail(log);
  };
  ProgressMeter m({.total_steps = 100'000, .warmup_steps = 0});
  m.Sample(0, 0);
  m.Sample(0.5, 700);
  run::LogTail tail = tail_of("pbac train: ...\n" + m.Line() + "\n");
  EXPECT_EQ(tail.step, 700);
  EXPECT_EQ(tail.steps_per_s, 0);  // "--": not known
  m.Sample(2, 2'000);
  tail = tail_of(m.Line() + "\n");
  EXPECT_EQ(tail.step, 2'000);
  EXPECT_EQ(tail.steps_per_s, 1000);
  // The line of earlier versions still reads.
  tail = tail_of("step 1025/2000 (51%), 43 steps/s, ETA 23 s, last eval 1.5\n");
  EXPECT_EQ(tail.step, 1025);
  EXPECT_EQ(tail.steps_per_s, 43);
  std::filesystem::remove(log);
}

}  // namespace
}  // namespace pbac::app
