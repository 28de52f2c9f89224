// core/error.h and core/config.h: error kinds, exit codes, context, PBAC_CHECK, RequireConfig.
#include "core/error.h"

#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "core/config.h"

namespace pbac::core {
namespace {

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

TEST(Error, ExitCodes) {
  EXPECT_EQ(ExitCode(ErrorKind::kUsage), 2);
  EXPECT_EQ(ExitCode(ErrorKind::kInputData), 3);
  EXPECT_EQ(ExitCode(ErrorKind::kIo), 4);
  EXPECT_EQ(ExitCode(ErrorKind::kNumerical), 5);
  EXPECT_EQ(ExitCode(ErrorKind::kInternal), 70);
  static_assert(ExitCode(ErrorKind::kInternal) == 70, "usable in constant expressions");

  EXPECT_EQ(Error(ErrorKind::kUsage, "x").exit_code(), 2);
  EXPECT_EQ(Error(ErrorKind::kInputData, "x").exit_code(), 3);
  EXPECT_EQ(Error(ErrorKind::kIo, "x").exit_code(), 4);
  EXPECT_EQ(Error(ErrorKind::kNumerical, "x").exit_code(), 5);
  EXPECT_EQ(Error(ErrorKind::kInternal, "x").exit_code(), 70);
}

TEST(Error, KindNames) {
  EXPECT_EQ(ErrorKindName(ErrorKind::kUsage), "usage error");
  EXPECT_EQ(ErrorKindName(ErrorKind::kInputData), "input data error");
  EXPECT_EQ(ErrorKindName(ErrorKind::kIo), "I/O error");
  EXPECT_EQ(ErrorKindName(ErrorKind::kNumerical), "numerical error");
  EXPECT_EQ(ErrorKindName(ErrorKind::kInternal), "internal error");
  EXPECT_EQ(ErrorKindName(static_cast<ErrorKind>(1)), "error");
}

TEST(Error, KindAndMessage) {
  const Error e(ErrorKind::kIo, "disk full");
  EXPECT_EQ(e.kind(), ErrorKind::kIo);
  EXPECT_STREQ(e.what(), "disk full");
  const std::runtime_error& base = e;
  EXPECT_STREQ(base.what(), "disk full");
}

TEST(Error, AddContextPrefixesOutermostFirst) {
  Error e(ErrorKind::kInputData, "msg");
  Error& same = e.AddContext("inner").AddContext("outer");
  EXPECT_EQ(&same, &e);
  EXPECT_STREQ(e.what(), "outer: inner: msg");
  EXPECT_EQ(e.kind(), ErrorKind::kInputData);
  // Seen through the base class, too (what() is virtual).
  const std::exception& base = e;
  EXPECT_STREQ(base.what(), "outer: inner: msg");
}

TEST(Error, AddContextWhileUnwinding) {
  auto load = [] { throw Error(ErrorKind::kInputData, "bad magic number"); };
  auto open = [&] {
    try {
      load();
    } catch (Error& e) {
      e.AddContext("model.xml");
      throw;  // rethrows the same, annotated object
    }
  };
  try {
    try {
      open();
    } catch (Error& e) {
      e.AddContext("loading task 'hopper'");
      throw;
    }
  } catch (const std::exception& e) {
    EXPECT_STREQ(e.what(), "loading task 'hopper': model.xml: bad magic number");
    const auto* error = dynamic_cast<const Error*>(&e);
    ASSERT_NE(error, nullptr);
    EXPECT_EQ(error->exit_code(), 3);
  }
}

TEST(Error, FailFormats) {
  try {
    Fail(ErrorKind::kIo, "wrote {} of {} bytes to '{}'", 3, 10, "out.bin");
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kIo);
    EXPECT_STREQ(e.what(), "wrote 3 of 10 bytes to 'out.bin'");
    return;
  }
  FAIL() << "Fail did not throw";
}

TEST(Error, FailWithoutArguments) {
  try {
    Fail(ErrorKind::kNumerical, "loss is NaN");
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kNumerical);
    EXPECT_STREQ(e.what(), "loss is NaN");
    return;
  }
  FAIL() << "Fail did not throw";
}

TEST(Check, ThrowsInternalWithFileLineConditionAndMessage) {
  const int rows = 3, num_envs = 4;
  int line = 0;
  try {
    line = __LINE__ + 1;
    PBAC_CHECK(rows == num_envs, "action batch has {} rows, expected {}", rows, num_envs);
    FAIL() << "PBAC_CHECK did not throw";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.kind(), ErrorKind::kInternal);
    EXPECT_EQ(e.exit_code(), 70);
    EXPECT_TRUE(Contains(what, "error_test.cc:" + std::to_string(line) + ":")) << what;
    EXPECT_TRUE(Contains(what, "check failed: rows == num_envs: ")) << what;
    EXPECT_TRUE(Contains(what, "action batch has 3 rows, expected 4")) << what;
  }
}

TEST(Check, MessageNotEvaluatedWhenConditionHolds) {
  int condition_evaluations = 0;
  int message_evaluations = 0;
  auto count_condition = [&] { return ++condition_evaluations > 0; };
  auto count_message = [&] { return ++message_evaluations; };
  for (int i = 0; i < 5; ++i) PBAC_CHECK(count_condition(), "evaluated {}", count_message());
  EXPECT_EQ(condition_evaluations, 5);  // exactly once per check
  EXPECT_EQ(message_evaluations, 0);

  EXPECT_THROW(PBAC_CHECK(!count_condition(), "evaluated {}", count_message()), Error);
  EXPECT_EQ(condition_evaluations, 6);
  EXPECT_EQ(message_evaluations, 1);
}

TEST(Check, UsableAsSingleStatement) {
  // The do/while(false) wrapper makes the macro safe in an unbraced if/else.
  int x = 1;
  if (x == 1)
    PBAC_CHECK(x == 1, "x is {}", x);
  else
    x = 2;
  EXPECT_EQ(x, 1);
}

TEST(RequireConfig, MessageNamesKeyValueAndExpectation) {
  EXPECT_NO_THROW(RequireConfig(true, "num_envs", 0, ">= 1"));
  try {
    RequireConfig(false, "num_envs", 0, ">= 1");
    FAIL() << "RequireConfig did not throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage);
    EXPECT_EQ(e.exit_code(), 2);
    EXPECT_STREQ(e.what(), "num_envs = 0: expected >= 1");
  }
  try {
    RequireConfig(false, "lr", 1.5, "in (0, 1]");
    FAIL() << "RequireConfig did not throw";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "lr = 1.5: expected in (0, 1]");
  }
  try {
    RequireConfig(false, "task", std::string("hoper"), "one of cartpole-swingup, hopper-hop");
    FAIL() << "RequireConfig did not throw";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "task = hoper: expected one of cartpole-swingup, hopper-hop");
  }
}

}  // namespace
}  // namespace pbac::core
