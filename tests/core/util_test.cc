// core/log.h, core/function_ref.h, core/tensor_view.h, core/phase_timer.h.
#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/function_ref.h"
#include "core/log.h"
#include "core/phase_timer.h"
#include "core/tensor_view.h"

namespace pbac::core {
namespace {

TEST(PhaseTimer, SwitchEndsTheRunningPhaseAndStartsTheNext) {
  constexpr std::array<const char*, 3> kNames = {"a", "b", "c"};
  PhaseTimer timer(kNames);
  ASSERT_EQ(timer.num_phases(), 3);
  EXPECT_EQ(timer.name(1), "b");
  const auto sleep = [](int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); };
  for (int round = 0; round < 2; ++round) {
    PhaseTimer::Switch(&timer, 0);
    sleep(20);
    PhaseTimer::Switch(&timer, 2);
    sleep(5);
    PhaseTimer::Stop(&timer);
    sleep(30);  // stopped: counted nowhere
  }
  EXPECT_EQ(timer.count(0), 2);
  EXPECT_EQ(timer.count(1), 0);
  EXPECT_EQ(timer.count(2), 2);
  EXPECT_GE(timer.seconds(0), 0.040);
  EXPECT_GE(timer.seconds(2), 0.010);
  EXPECT_LT(timer.seconds(2), timer.seconds(0));
  EXPECT_EQ(timer.seconds(1), 0.0);
  EXPECT_LT(timer.total_seconds(), 0.100);  // the 60 ms while stopped are not in it
  EXPECT_DOUBLE_EQ(timer.total_seconds(), timer.seconds(0) + timer.seconds(2));
  timer.Reset();
  EXPECT_EQ(timer.total_seconds(), 0.0);
  EXPECT_EQ(timer.count(0), 0);
  PhaseTimer::Switch(nullptr, 1);  // a null timer is a no-op
  PhaseTimer::Stop(nullptr);
}

TEST(Log, ParseLogLevel) {
  EXPECT_EQ(ParseLogLevel("debug"), LogLevel::kDebug);
  EXPECT_EQ(ParseLogLevel("info"), LogLevel::kInfo);
  EXPECT_EQ(ParseLogLevel("warning"), LogLevel::kWarning);
  EXPECT_EQ(ParseLogLevel("error"), LogLevel::kError);
  EXPECT_EQ(ParseLogLevel("off"), LogLevel::kOff);
  for (const char* bad : {"", "INFO", "warn", "verbose"}) {
    try {
      ParseLogLevel(bad);
      ADD_FAILURE() << "no throw for '" << bad << "'";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kUsage);
      EXPECT_NE(std::string(e.what()).find("'" + std::string(bad) + "'"), std::string::npos)
          << e.what();
    }
  }
}

TEST(Log, InitLoggingSetsLevelOfSharedLogger) {
  EXPECT_EQ(&Log(), &Log());
  InitLogging(LogLevel::kError);
  EXPECT_EQ(Log().level(), spdlog::level::err);
  EXPECT_FALSE(Log().should_log(spdlog::level::warn));
  InitLogging(LogLevel::kDebug);
  EXPECT_EQ(Log().level(), spdlog::level::debug);
  InitLogging(LogLevel::kWarning);
  EXPECT_EQ(Log().level(), spdlog::level::warn);
  InitLogging(LogLevel::kOff);
  EXPECT_EQ(Log().level(), spdlog::level::off);
  InitLogging(LogLevel::kInfo);
  EXPECT_EQ(Log().level(), spdlog::level::info);
}

int Apply(FunctionRef<int(int, int)> f, int a, int b) { return f(a, b); }

TEST(FunctionRef, CallsLambdasAndFunctors) {
  int calls = 0;
  auto add = [&](int a, int b) {
    ++calls;
    return a + b;
  };
  EXPECT_EQ(Apply(add, 2, 3), 5);
  EXPECT_EQ(Apply([](int a, int b) { return a * b; }, 4, 5), 20);
  EXPECT_EQ(calls, 1);

  struct Sub {
    int operator()(int a, int b) const { return a - b; }
  };
  const Sub sub;
  EXPECT_EQ(Apply(sub, 9, 4), 5);

  // References the callable, does not copy it: state changes are visible.
  int total = 0;
  auto accumulate = [&total](int x) { total += x; };
  FunctionRef<void(int)> ref = accumulate;
  ref(3);
  ref(4);
  EXPECT_EQ(total, 7);

  // Copying a FunctionRef refers to the same callable.
  FunctionRef<void(int)> copy = ref;
  copy(10);
  EXPECT_EQ(total, 17);

  // Move-only arguments are forwarded.
  auto size_of = [](std::vector<int> v) { return static_cast<int>(v.size()); };
  FunctionRef<int(std::vector<int>)> by_value = size_of;
  EXPECT_EQ(by_value(std::vector<int>{1, 2, 3}), 3);

  static_assert(!std::is_constructible_v<FunctionRef<int(int)>, int>);
  static_assert(sizeof(FunctionRef<void()>) == 2 * sizeof(void*));
}

TEST(MatrixView, RowsAndSize) {
  std::vector<float> data = {0, 1, 2, 3, 4, 5};
  MatrixView<float> m(data.data(), 2, 3);
  EXPECT_EQ(m.size(), 6);
  EXPECT_EQ(m.row(0), data.data());
  EXPECT_EQ(m.row(1), data.data() + 3);
  EXPECT_EQ(m.row(1)[2], 5.0f);
  m.row(1)[0] = 30;
  EXPECT_EQ(data[3], 30.0f);

  const MatrixView<const float> c = m;  // view of const from view of mutable
  EXPECT_EQ(c.data, m.data);
  EXPECT_EQ(c.rows, 2);
  EXPECT_EQ(c.cols, 3);
  EXPECT_EQ(c.row(1)[0], 30.0f);

  const MatrixView<double> empty;
  EXPECT_EQ(empty.data, nullptr);
  EXPECT_EQ(empty.size(), 0);
}

}  // namespace
}  // namespace pbac::core
