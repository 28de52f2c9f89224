#include "core/dir_lock.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>

#include <fmt/format.h>

#include "core/error.h"

namespace pbac::core {
namespace {

struct flock WholeFile(short type) {
  struct flock lock {};
  lock.l_type = type;
  lock.l_whence = SEEK_SET;
  lock.l_start = 0;
  lock.l_len = 0;  // to the end, however long
  return lock;
}

// The pid written in the lock file; 0 when it cannot be read (a holder that has not written yet).
pid_t PidInFile(int fd) {
  char text[32] = {};
  const ssize_t n = ::pread(fd, text, sizeof(text) - 1, 0);
  if (n <= 0) return 0;
  return static_cast<pid_t>(std::strtol(text, nullptr, 10));
}

}  // namespace

DirLock DirLock::Acquire(const std::filesystem::path& dir, std::string_view what) {
  const std::filesystem::path path = dir / kFileName;
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    Fail(ErrorKind::kIo, "cannot create the lock file {}: {}", path.string(), std::strerror(errno));
  }
  struct flock lock = WholeFile(F_WRLCK);
  if (::fcntl(fd, F_OFD_SETLK, &lock) != 0) {
    const int err = errno;
    const pid_t holder = PidInFile(fd);
    ::close(fd);
    if (err == EAGAIN || err == EACCES) {
      Fail(ErrorKind::kUsage,
           "{} {} is being written by process {}; wait for it to finish or stop it "
           "(kill -TERM {}) first",
           what, dir.string(), holder > 0 ? std::to_string(holder) : "(unknown pid)",
           holder > 0 ? std::to_string(holder) : "PID");
    }
    Fail(ErrorKind::kIo, "cannot lock {}: {}", path.string(), std::strerror(err));
  }
  const std::string pid = fmt::format("{}\n", ::getpid());
  if (::ftruncate(fd, 0) != 0 ||
      ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    const int err = errno;
    ::close(fd);
    Fail(ErrorKind::kIo, "cannot write the lock file {}: {}", path.string(), std::strerror(err));
  }
  return DirLock(fd);
}

std::optional<pid_t> DirLock::Holder(const std::filesystem::path& dir) {
  const std::filesystem::path path = dir / kFileName;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  struct flock probe = WholeFile(F_WRLCK);
  std::optional<pid_t> holder;
  if (::fcntl(fd, F_OFD_GETLK, &probe) == 0 && probe.l_type != F_UNLCK) holder = PidInFile(fd);
  ::close(fd);
  return holder;
}

DirLock& DirLock::operator=(DirLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

DirLock::~DirLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the only descriptor of the description releases the lock
}

}  // namespace pbac::core
