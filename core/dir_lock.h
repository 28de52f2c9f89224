// One writer per folder: an advisory lock on DIR/run.lock, held for the writer's lifetime.
//
//   core::DirLock lock = core::DirLock::Acquire(run_dir, "run folder");  // kUsage when held
//   if (auto pid = core::DirLock::Holder(run_dir)) ...                  // who writes it, if anyone
//
// The lock is an open-file-description lock (fcntl F_OFD_SETLK): the kernel releases it when the
// holder exits, however it exits (SIGKILL included), so a crashed writer never leaves a stale
// lock, and unlike a classic POSIX lock it survives the holder opening and closing the same file
// elsewhere (Holder() in the same process). The file holds the holder's pid, for messages and for
// `pbac sweep` to tell which process writes which folder; it stays after the lock is released and
// its presence alone means nothing. The lock is advisory: only pbac's writers take it.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <optional>
#include <string_view>

namespace pbac::core {

class DirLock {
 public:
  static constexpr const char* kFileName = "run.lock";

  // Locks `dir` (which must exist). Held by another process: core::Error(kUsage) "<what> DIR is
  // being written by process PID; ..." (exit 2); the lock file cannot be created: kIo.
  static DirLock Acquire(const std::filesystem::path& dir, std::string_view what);
  // The pid of the process holding dir's lock (0 when it is held but the pid is not yet written),
  // or nullopt when nobody holds it (or there is no lock file). Takes no lock itself.
  static std::optional<pid_t> Holder(const std::filesystem::path& dir);

  DirLock(DirLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  DirLock& operator=(DirLock&& other) noexcept;
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;
  ~DirLock();

 private:
  explicit DirLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

}  // namespace pbac::core
