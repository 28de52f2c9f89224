// A user's MJCF file (env.model_file) recorded by content, so that a run is never evaluated,
// exported or resumed on a different model that happens to have the same path.
//
//   provenance["model_file"] = run::ModelFileRecord(run.model_file);   // pbac train
//   run::RequireUnchangedModelFile(run_dir, "pbac eval", allow_changed);
//
// The record is {"path", "bytes", "sha256"} (SHA-256 of the file's bytes, lower-case hex) under
// "provenance" in the run's config.json; runs without a model file, or written before the
// record existed, have none and are not checked.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace pbac::run {

struct FileDigest {
  int64_t bytes = 0;
  std::string sha256;  // 64 lower-case hex digits
};

// The size and SHA-256 of `path`; core::Error(kInputData) naming the path when it cannot be read.
FileDigest DigestFile(const std::string& path);

nlohmann::json ModelFileRecord(const std::string& path);

// Compares the record in run_dir/config.json with the file at the recorded path now (a
// config.json that cannot be parsed is left to the caller's own reading of it). A missing or changed file is core::Error(kInputData) naming the file, both sizes and
// both hashes, unless `allow_changed`, which logs the same as a warning and returns (a missing
// file still fails: there is nothing to load). `command` starts the warning ("pbac eval").
void RequireUnchangedModelFile(const std::filesystem::path& run_dir, std::string_view command,
                               bool allow_changed);

}  // namespace pbac::run
