// Checks of the paths a user gives for pbac to write into, before any work: one line naming the
// key (or flag), the value and what was expected (core::Error(kUsage)), instead of a filesystem
// exception or a misleading "no space" later.
//
//   core::RequireOutputFolder("logging.result_path", run.result_path);
//   core::RequireOutputFile("--out", out_path);
#pragma once

#include <filesystem>
#include <string_view>

namespace pbac::core {

// A folder that will be created if missing, then written into: not empty; not an existing file;
// its nearest existing ancestor a folder that is writable and not on a kernel pseudo file system
// (/proc, /sys, cgroup, debugfs, devpts).
void RequireOutputFolder(std::string_view key, const std::filesystem::path& path);

// A file that will be created or replaced: not empty, not an existing folder, and its folder
// passes RequireOutputFolder.
void RequireOutputFile(std::string_view key, const std::filesystem::path& path);

}  // namespace pbac::core
