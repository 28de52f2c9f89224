// A run's folder of checkpoints: ckpt_<step>.pbac files, a `latest` pointer, the newest N kept.
//
//   core::CheckpointStore store(run_dir / "checkpoints", /*keep_last=*/2);
//   store.Save(writer, global_step);          // ckpt_000000050000.pbac, then `latest`, then prune
//   const auto found = store.FindNewestValid();
//   for (const std::string& why : found.refused) log(why);   // damaged newer ones, newest first
//   if (found.path) Resume(*found.path);
//
// Contract:
// - Save commits the checkpoint atomically (core::CheckpointWriter::Commit), then rewrites
//   `latest` (one line: the file name) the same way (temp file, fsync, rename, fsync folder),
//   then deletes all but the keep_last newest checkpoints and any temp file a killed writer left.
//   A crash at any moment leaves every previously committed checkpoint intact.
// - FindNewestValid tries the checkpoints newest step first and returns the first whose header,
//   table and every section CRC check out; `refused` says, one line each, why each newer one was
//   skipped. The step order decides, not `latest` (which a crash can leave one behind); `latest`
//   is for people and tools.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/checkpoint_file.h"

namespace pbac::core {

class CheckpointStore {
 public:
  // keep_last >= 1. The folder is created on the first Save.
  CheckpointStore(std::filesystem::path dir, int keep_last);

  const std::filesystem::path& dir() const { return dir_; }
  static std::string FileName(int64_t step);  // "ckpt_000000050000.pbac"

  std::filesystem::path Save(const CheckpointWriter& writer, int64_t step) const;

  // Checkpoint files in the folder, newest step first.
  std::vector<std::filesystem::path> List() const;

  struct Found {
    std::optional<std::filesystem::path> path;  // the newest valid checkpoint, if any
    std::vector<std::string> refused;           // why each newer one was skipped
  };
  Found FindNewestValid() const;

 private:
  std::filesystem::path dir_;
  int keep_last_;
};

}  // namespace pbac::core
