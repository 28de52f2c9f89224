// core::DirLock: one writer per folder, released by the kernel when the holder dies.
#include "core/dir_lock.h"

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "core/error.h"

namespace pbac::core {
namespace {

namespace fs = std::filesystem;

class DirLockTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("pbac_dir_lock_{}", ::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A child process that takes the lock, signals through a pipe and sleeps until killed.
  pid_t StartHolder() {
    int ready[2];
    EXPECT_EQ(::pipe(ready), 0);
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(ready[0]);
      const DirLock lock = DirLock::Acquire(dir_, "run folder");
      const char byte = 1;
      [[maybe_unused]] const ssize_t n = ::write(ready[1], &byte, 1);
      while (true) ::pause();
    }
    ::close(ready[1]);
    char byte = 0;
    EXPECT_EQ(::read(ready[0], &byte, 1), 1);
    ::close(ready[0]);
    return pid;
  }

  fs::path dir_;
};

TEST_F(DirLockTest, NoLockFileMeansNoHolder) { EXPECT_FALSE(DirLock::Holder(dir_).has_value()); }

TEST_F(DirLockTest, AnotherProcessIsRefusedNamingTheHolderUntilItDies) {
  const pid_t holder = StartHolder();
  ASSERT_EQ(DirLock::Holder(dir_), holder);
  try {
    DirLock::Acquire(dir_, "run folder");
    FAIL() << "a second writer was let in";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage);
    EXPECT_NE(std::string(e.what()).find(fmt::format("is being written by process {}", holder)),
              std::string::npos)
        << e.what();
  }
  // SIGKILL: no chance to clean up; the kernel releases the lock.
  ::kill(holder, SIGKILL);
  int status = 0;
  ::waitpid(holder, &status, 0);
  EXPECT_FALSE(DirLock::Holder(dir_).has_value());
  EXPECT_NO_THROW(DirLock::Acquire(dir_, "run folder"));
}

TEST_F(DirLockTest, HeldInThisProcessAndSurvivesAHolderQuery) {
  DirLock lock = DirLock::Acquire(dir_, "run folder");
  // Holder() opens and closes the same file: a classic POSIX lock would be dropped here.
  EXPECT_EQ(DirLock::Holder(dir_), ::getpid());
  EXPECT_EQ(DirLock::Holder(dir_), ::getpid());
  EXPECT_THROW(DirLock::Acquire(dir_, "run folder"), Error);
  DirLock moved = std::move(lock);
  EXPECT_EQ(DirLock::Holder(dir_), ::getpid());
  { DirLock gone = std::move(moved); }
  EXPECT_FALSE(DirLock::Holder(dir_).has_value());
}

TEST_F(DirLockTest, MissingFolderIsAnIoError) {
  try {
    DirLock::Acquire(dir_ / "absent", "run folder");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kIo);
    EXPECT_NE(std::string(e.what()).find("absent/run.lock"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pbac::core
