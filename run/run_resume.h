// What `pbac train --resume` needs to find and check the run it continues.
//
// A run folder (runs/{env}/{algo}/seed_NNN/{run_id}/) is resumable when its config.json holds
// the same configuration as the new command line, apart from the keys a resume may change (they
// do not change anything the run computed up to its checkpoint): training.max_steps,
// system.threads and every logging.* key.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace pbac::run {

bool ResumeMayChange(std::string_view key);
// Those keys for a message: "training.max_steps, system.threads, logging.*".
std::string ResumeChangeableText();

// One line per differing key ("model.num_critics: the run has 10, this command 5"), keys in
// order, ResumeMayChange keys left out. A key the run does not have is no difference when this
// command has it at its default (DefaultRunConfig of config's model.name): a run written before
// pbac added the key continues, and any other value of it is refused. Configs are
// Settings::ToJson() objects (section -> key -> value).
std::vector<std::string> ConfigDifferences(const nlohmann::json& run_config,
                                           const nlohmann::json& config);

// `config` without the ResumeMayChange keys: what a checkpoint records (so that it does not
// depend on the result folder or the thread count).
nlohmann::json WithoutResumableKeys(const nlohmann::json& config);

// The "config" object of dir/config.json; throws core::Error(kInputData) naming the file when it
// is missing or not such a file.
nlohmann::json ReadRunConfig(const std::filesystem::path& dir);

// provenance::BuildName of the provenance in dir/config.json: the build that last wrote the run
// (a resume rewrites it). Read like ReadRunConfig.
std::string RunBuildName(const std::filesystem::path& dir);

// The newest unfinished run folder under `seed_dir` (the folder of one env/algo/seed): same
// config (ConfigDifferences empty), at least one checkpoint file in checkpoints/, and no
// summary.json (a finished run; continue one with --resume PATH). Unreadable or foreign folders
// are skipped.
std::optional<std::filesystem::path> FindResumableRun(const std::filesystem::path& seed_dir,
                                                      const nlohmann::json& config);

// The newest finished run folder under `seed_dir` with the same config (a complete
// summary.json), the env steps its summary records, and whether training.stop_when_solved ended
// it ("stopped": "solved"): such a run is done for good, whatever training.max_steps asks.
struct FinishedRun {
  std::filesystem::path dir;
  int64_t env_steps = 0;
  bool solved = false;
};

// True when a summary.json object records a run that training.stop_when_solved ended.
bool SummarySaysSolved(const nlohmann::json& summary);
std::optional<FinishedRun> FindFinishedRun(const std::filesystem::path& seed_dir,
                                           const nlohmann::json& config);

}  // namespace pbac::run
