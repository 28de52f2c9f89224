// core/signals.h: flags set by SIGTERM, SIGINT and SIGUSR1, handlers restored afterwards.
#include "core/signals.h"

#include <csignal>

#include <gtest/gtest.h>

namespace pbac::core {
namespace {

TEST(SignalWatch, StopSignalsAreRecordedOnceAndCheckpointRequestsConsumed) {
  {
    SignalWatch watch;
    EXPECT_EQ(watch.stop_signal(), 0);
    EXPECT_FALSE(watch.checkpoint_requested());
    std::raise(SIGUSR1);
    std::raise(SIGUSR1);
    EXPECT_TRUE(watch.checkpoint_requested());  // both requests fold into one save
    EXPECT_FALSE(watch.checkpoint_requested());
    std::raise(SIGTERM);
    EXPECT_EQ(watch.stop_signal(), SIGTERM);
    EXPECT_EQ(SignalWatch::ExitCodeFor(watch.stop_signal()), 143);
    EXPECT_EQ(SignalWatch::ExitCodeFor(SIGINT), 130);
  }
  {
    SignalWatch watch;  // a new watch starts clean
    EXPECT_EQ(watch.stop_signal(), 0);
    std::raise(SIGINT);
    EXPECT_EQ(watch.stop_signal(), SIGINT);
  }
  // Handlers restored: the default SIGUSR1 action would kill the process, so check the
  // disposition instead of raising.
  struct sigaction current {};
  sigaction(SIGUSR1, nullptr, &current);
  EXPECT_EQ(current.sa_handler, SIG_DFL);
}

TEST(SignalWatchDeathTest, SecondStopSignalKillsTheProcess) {
  EXPECT_EXIT(
      {
        SignalWatch watch;
        std::raise(SIGTERM);
        std::raise(SIGTERM);  // default action: the process dies of SIGTERM
        std::exit(0);
      },
      ::testing::KilledBySignal(SIGTERM), "");
}

}  // namespace
}  // namespace pbac::core
