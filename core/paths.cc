#include "core/paths.h"

#include <sys/statfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "core/error.h"

namespace pbac::core {
namespace {

namespace fs = std::filesystem;

// Kernel pseudo file systems (statfs f_type, linux/magic.h): nothing pbac writes belongs there.
const char* PseudoFileSystem(const fs::path& existing) {
  struct statfs st {};
  if (::statfs(existing.c_str(), &st) != 0) return nullptr;
  switch (static_cast<unsigned long>(st.f_type)) {
    case 0x9fa0: return "/proc";
    case 0x62656572: return "sysfs";
    case 0x27e0eb: return "cgroup";
    case 0x63677270: return "cgroup2";
    case 0x64626720: return "debugfs";
    case 0x1cd1: return "devpts";
    default: return nullptr;
  }
}

}  // namespace

void RequireOutputFolder(std::string_view key, const fs::path& path) {
  if (path.empty()) {
    Fail(ErrorKind::kUsage, "{} = \"\": expected a folder path", key);
  }
  std::error_code ec;
  if (fs::exists(path, ec) && !fs::is_directory(path, ec)) {
    Fail(ErrorKind::kUsage, "{} = \"{}\": expected a folder, found a file", key, path.string());
  }
  fs::path probe = fs::absolute(path, ec);
  if (ec) Fail(ErrorKind::kUsage, "{} = \"{}\": not a usable path ({})", key, path.string(), ec.message());
  while (!fs::exists(probe, ec) && probe.has_parent_path() && probe != probe.parent_path()) {
    probe = probe.parent_path();
  }
  if (!fs::is_directory(probe, ec)) {
    Fail(ErrorKind::kUsage, "{} = \"{}\": {} is not a folder, so nothing can be created below it",
         key, path.string(), probe.string());
  }
  if (const char* pseudo = PseudoFileSystem(probe)) {
    Fail(ErrorKind::kUsage, "{} = \"{}\": {} is on {}, a kernel pseudo file system; expected a "
         "folder on a disk", key, path.string(), probe.string(), pseudo);
  }
  if (::access(probe.c_str(), W_OK | X_OK) != 0) {
    Fail(ErrorKind::kUsage, "{} = \"{}\": cannot write in {}: {}", key, path.string(),
         probe.string(), std::strerror(errno));
  }
}

void RequireOutputFile(std::string_view key, const fs::path& path) {
  if (path.empty()) Fail(ErrorKind::kUsage, "{} = \"\": expected a file path", key);
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    Fail(ErrorKind::kUsage, "{} = \"{}\": expected a file, found a folder", key, path.string());
  }
  const fs::path folder = path.has_parent_path() ? path.parent_path() : fs::path(".");
  RequireOutputFolder(key, folder);
}

}  // namespace pbac::core
