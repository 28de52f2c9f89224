#include "core/checkpoint_store.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <system_error>

#include <fmt/format.h>

#include "core/error.h"

namespace pbac::core {
namespace {

namespace fs = std::filesystem;

constexpr std::string_view kPrefix = "ckpt_", kSuffix = ".pbac", kLatest = "latest";

// The step in "ckpt_<digits>.pbac", or nothing for any other name.
std::optional<int64_t> StepOf(const std::string& name) {
  if (name.size() <= kPrefix.size() + kSuffix.size() || !name.starts_with(kPrefix) ||
      !name.ends_with(kSuffix)) {
    return std::nullopt;
  }
  const char* first = name.data() + kPrefix.size();
  const char* last = name.data() + name.size() - kSuffix.size();
  int64_t step = 0;
  const auto [end, ec] = std::from_chars(first, last, step);
  if (ec != std::errc() || end != last || step < 0) return std::nullopt;
  return step;
}

}  // namespace

CheckpointStore::CheckpointStore(std::filesystem::path dir, int keep_last)
    : dir_(std::move(dir)), keep_last_(keep_last) {
  PBAC_CHECK(keep_last >= 1, "keep_last {} < 1", keep_last);
}

std::string CheckpointStore::FileName(int64_t step) {
  return fmt::format("{}{:012d}{}", kPrefix, step, kSuffix);
}

std::vector<fs::path> CheckpointStore::List() const {
  std::vector<std::pair<int64_t, fs::path>> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir_, ec)) {
    if (const auto step = StepOf(entry.path().filename().string())) {
      found.emplace_back(*step, entry.path());
    }
  }
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<fs::path> paths;
  for (auto& [step, path] : found) paths.push_back(std::move(path));
  return paths;
}

fs::path CheckpointStore::Save(const CheckpointWriter& writer, int64_t step) const {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) Fail(ErrorKind::kIo, "cannot create checkpoint folder {}: {}", dir_.string(), ec.message());
  const fs::path path = dir_ / FileName(step);
  writer.Commit(path);
  const std::string latest = FileName(step) + "\n";
  WriteFileAtomically(dir_ / kLatest, latest.size(), [&](int fd) {
    return ::write(fd, latest.data(), latest.size()) == static_cast<ssize_t>(latest.size())
               ? 0
               : (errno != 0 ? errno : ENOSPC);
  });
  const std::vector<fs::path> all = List();
  for (size_t i = static_cast<size_t>(keep_last_); i < all.size(); ++i) fs::remove(all[i], ec);
  // Temp files of writers killed mid-commit (".ckpt_....pbac.tmp.<pid>", ".latest.tmp.<pid>").
  for (const auto& entry : fs::directory_iterator(dir_, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with(".") && name.find(".tmp.") != std::string::npos) fs::remove(entry.path(), ec);
  }
  return path;
}

CheckpointStore::Found CheckpointStore::FindNewestValid() const {
  Found found;
  for (const fs::path& path : List()) {
    try {
      CheckpointReader::Open(path).VerifyAll();
      found.path = path;
      return found;
    } catch (const Error& e) {
      found.refused.push_back(e.what());
    }
  }
  return found;
}

}  // namespace pbac::core
