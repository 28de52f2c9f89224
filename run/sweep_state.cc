#include "run/sweep_state.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <map>

#include <fmt/format.h>

#include "run/run_resume.h"
#include "core/checkpoint_file.h"
#include "core/checkpoint_store.h"
#include "core/dir_lock.h"
#include "core/error.h"
#include "run/sweep_spec.h"

namespace pbac::run {
namespace {

namespace fs = std::filesystem;

constexpr const char* kSchema = "pbac-sweep-manifest";
constexpr int kVersion = 1;

// What summary.json says: its env_steps, and whether training.stop_when_solved ended the run.
struct Summary {
  int64_t steps = 0;
  bool solved = false;
};

// nullopt when the file is missing or is not a run summary.
std::optional<Summary> ReadSummary(const fs::path& dir) {
  std::ifstream in(dir / "summary.json");
  if (!in) return std::nullopt;
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("env_steps") || !j["env_steps"].is_number_integer()) {
    return std::nullopt;
  }
  return Summary{j["env_steps"].get<int64_t>(), run::SummarySaysSolved(j)};
}

const std::map<std::string, RunState>& StatesByName() {
  static const std::map<std::string, RunState> kStates = {
      {"pending", RunState::kPending},
      {"running", RunState::kRunning},
      {"done", RunState::kDone},
      {"failed", RunState::kFailed},
      {"resumable", RunState::kResumable}};
  return kStates;
}

}  // namespace

LogTail ReadLogTail(const fs::path& log) {
  constexpr std::streamoff kTailBytes = 64 * 1024;
  LogTail tail;
  std::ifstream in(log, std::ios::binary);
  if (!in) return tail;
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(std::max<std::streamoff>(0, size - kTailBytes));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t header = text.rfind(kAttemptHeader);
  if (header != std::string::npos) text.erase(0, header);
  std::istringstream lines(text);
  std::string line, last, error;
  while (std::getline(lines, line)) {
    // Progress lines may share a line with a terminal's carriage returns: take the last segment.
    const size_t cr = line.rfind('\r');
    if (cr != std::string::npos) line.erase(0, cr + 1);
    long long step = 0, total = 0;
    double percent = 0, sps = 0;
    // "step N/M (P%), X steps/s, ..." (apps/pbac/progress.h); "-- steps/s" while the rate is not
    // known yet: the step counts, the rate is 0.
    const int fields = std::sscanf(line.c_str(), "step %lld/%lld (%lf%%), %lf steps/s", &step,
                                   &total, &percent, &sps);
    if (fields == 4 || (fields == 3 && line.find("), -- steps/s") != std::string::npos)) {
      tail.step = step;
      tail.steps_per_s = fields == 4 ? sps : 0;
    }
    if (line.starts_with("pbac: ")) error = line;
    if (!line.empty() && !line.starts_with(kAttemptHeader)) last = line;
  }
  tail.error = error.empty() ? last : error;
  return tail;
}

std::string_view RunStateName(RunState state) {
  for (const auto& [name, s] : StatesByName()) {
    if (s == state) return name;
  }
  return "?";
}

RunStatus FindRunOnDisk(const SweepRun& run) {
  std::vector<fs::path> dirs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(run.seed_dir, ec)) {
    if (entry.is_directory(ec)) dirs.push_back(entry.path());
  }
  // Run ids start with the UTC time: newest first.
  std::sort(dirs.begin(), dirs.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() > b.filename().string();
  });
  std::optional<RunStatus> done, resumable;
  for (const fs::path& dir : dirs) {
    try {
      if (!run::ConfigDifferences(run::ReadRunConfig(dir), run.config).empty()) continue;
    } catch (const core::Error&) {
      continue;  // not a run folder, or not one of ours
    }
    if (const std::optional<pid_t> pid = core::DirLock::Holder(dir)) {
      return {.state = RunState::kRunning, .run_dir = dir, .pid = *pid};
    }
    const std::optional<Summary> summary = ReadSummary(dir);
    // A run solved early (training.stop_when_solved) is done although short of max_steps.
    if (!done && summary && (summary->steps >= run.max_steps || summary->solved)) {
      done = RunStatus{.state = RunState::kDone, .run_dir = dir, .steps = summary->steps};
    } else if (!resumable && !core::CheckpointStore(dir / "checkpoints", 1).List().empty()) {
      resumable = RunStatus{.state = RunState::kResumable, .run_dir = dir,
                            .steps = summary ? summary->steps : 0};
    }
  }
  if (done) return *done;
  if (resumable) return *resumable;
  return {};
}

fs::path RunLogPath(const fs::path& sweep_dir, const SweepRun& run) {
  std::string name = run.id;
  for (size_t at = name.find('/'); at != std::string::npos; at = name.find('/', at + 2)) {
    name.replace(at, 1, "__");
  }
  return sweep_dir / "logs" / (name + ".log");
}

fs::path ManifestPath(const fs::path& sweep_dir) { return sweep_dir / "sweep.json"; }

void WriteManifest(const fs::path& sweep_dir, const Manifest& m) {
  PBAC_CHECK(m.runs.size() == m.status.size(), "manifest: {} runs, {} states", m.runs.size(),
             m.status.size());
  nlohmann::json counts = nlohmann::json::object();
  for (const auto& [name, state] : StatesByName()) counts[name] = 0;
  nlohmann::json runs = nlohmann::json::array();
  for (size_t i = 0; i < m.runs.size(); ++i) {
    const RunStatus& s = m.status[i];
    nlohmann::json r = m.runs[i].ToJson();
    r["state"] = RunStateName(s.state);
    r["run_dir"] = s.run_dir.string();
    r["pid"] = s.pid;
    r["steps"] = s.steps;
    r["exit_code"] = s.exit_code ? nlohmann::json(*s.exit_code) : nlohmann::json(nullptr);
    r["error"] = s.error;
    r["attempts"] = s.attempts;
    r["slurm_task"] = s.slurm_task;
    counts[std::string(RunStateName(s.state))] = counts[std::string(RunStateName(s.state))].get<int>() + 1;
    runs.push_back(std::move(r));
  }
  const std::string text = nlohmann::json{{"schema", kSchema},
                                          {"version", kVersion},
                                          {"spec", m.spec},
                                          {"threads_per_run", m.threads_per_run},
                                          {"counts", counts},
                                          {"runs", runs}}
                               .dump(2) +
                           "\n";
  std::error_code ec;
  fs::create_directories(sweep_dir, ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot create sweep folder {}: {}", sweep_dir.string(), ec.message());
  core::WriteFileAtomically(ManifestPath(sweep_dir), text.size(), [&](int fd) {
    size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
      if (n <= 0) return errno != 0 ? errno : EIO;
      done += static_cast<size_t>(n);
    }
    return 0;
  });
}

std::optional<Manifest> ReadManifest(const fs::path& sweep_dir) {
  const fs::path path = ManifestPath(sweep_dir);
  std::ifstream in(path);
  if (!in) return std::nullopt;
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || j.value("schema", "") != kSchema) {
    core::Fail(core::ErrorKind::kInputData, "{} is not a pbac sweep manifest", path.string());
  }
  if (j.value("version", 0) != kVersion) {
    core::Fail(core::ErrorKind::kInputData, "{}: manifest version {}, this pbac reads version {}",
               path.string(), j.value("version", 0), kVersion);
  }
  Manifest m;
  try {
    m.spec = j.at("spec");
    m.threads_per_run = j.at("threads_per_run").get<int>();
    for (const nlohmann::json& r : j.at("runs")) {
      m.runs.push_back(SweepRun::FromJson(r));
      RunStatus s;
      const auto state = StatesByName().find(r.at("state").get<std::string>());
      if (state == StatesByName().end()) {
        core::Fail(core::ErrorKind::kInputData, "run {}: unknown state {}", m.runs.back().id,
                   r.at("state").dump());
      }
      s.state = state->second;
      s.run_dir = r.at("run_dir").get<std::string>();
      s.pid = r.at("pid").get<pid_t>();
      s.steps = r.at("steps").get<int64_t>();
      if (!r.at("exit_code").is_null()) s.exit_code = r.at("exit_code").get<int>();
      s.error = r.at("error").get<std::string>();
      s.attempts = r.at("attempts").get<int>();
      s.slurm_task = r.at("slurm_task").get<std::string>();
      m.status.push_back(std::move(s));
    }
  } catch (const nlohmann::json::exception& e) {
    core::Fail(core::ErrorKind::kInputData, "{}: not a complete sweep manifest: {}", path.string(),
               e.what());
  } catch (core::Error& e) {
    e.AddContext(path.string());
    throw;
  }
  return m;
}

void RequireSameOrLargerGrid(const Manifest& previous, const std::vector<SweepRun>& runs,
                             const fs::path& sweep_dir) {
  std::map<std::string, const SweepRun*> by_id;
  for (const SweepRun& r : runs) by_id[r.id] = &r;
  for (const SweepRun& old : previous.runs) {
    const auto it = by_id.find(old.id);
    if (it == by_id.end()) {
      core::Fail(core::ErrorKind::kUsage,
                 "{} holds another sweep: its run {} is not in this grid; give this sweep "
                 "another --out, or a grid that contains the old one", sweep_dir.string(), old.id);
    }
    const std::vector<std::string> diff = run::ConfigDifferences(old.config, it->second->config);
    if (!diff.empty()) {
      core::Fail(core::ErrorKind::kUsage,
                 "{} holds another sweep: run {} had another configuration ({}); give this sweep "
                 "another --out", sweep_dir.string(), old.id, diff.front());
    }
  }
}

std::vector<std::string> TrainArgs(const SweepRun& run, const RunStatus& status) {
  constexpr const char* kProgressFlag = "--logging.progress_every_s=";
  constexpr int kProgressEveryS = 5;
  std::vector<std::string> args = {"train"};
  args.insert(args.end(), run.flags.begin(), run.flags.end());
  const bool has_progress_flag = std::any_of(run.flags.begin(), run.flags.end(),
                                             [&](const std::string& f) { return f.starts_with(kProgressFlag); });
  if (!has_progress_flag) args.push_back(fmt::format("{}{}", kProgressFlag, kProgressEveryS));
  args.push_back(status.run_dir.empty() ? "--resume=auto" : "--resume=" + status.run_dir.string());
  return args;
}

std::vector<RunStatus> CurrentStatus(const std::vector<SweepRun>& runs,
                                     const std::optional<Manifest>& previous, bool retry_failed) {
  std::map<std::string, const RunStatus*> recorded;
  if (previous) {
    for (size_t i = 0; i < previous->runs.size(); ++i) recorded[previous->runs[i].id] = &previous->status[i];
  }
  std::vector<RunStatus> out;
  out.reserve(runs.size());
  for (const SweepRun& run : runs) {
    RunStatus now = FindRunOnDisk(run);
    const auto it = recorded.find(run.id);
    if (it != recorded.end()) {
      const RunStatus& before = *it->second;
      now.attempts = before.attempts;
      now.slurm_task = before.slurm_task;
      const bool settled = now.state == RunState::kDone || now.state == RunState::kRunning;
      if (before.state == RunState::kFailed && !settled && !retry_failed) {
        now.state = RunState::kFailed;
        now.exit_code = before.exit_code;
        now.error = before.error;
      }
    }
    out.push_back(std::move(now));
  }
  return out;
}

}  // namespace pbac::run
