#include "apps/pbac/sweep_command.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include <fmt/format.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "run/sweep_local.h"
#include "run/sweep_slurm.h"
#include "run/sweep_spec.h"
#include "run/sweep_state.h"

namespace pbac::app {
namespace {

namespace fs = std::filesystem;

fs::path ThisExecutable() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot find the pbac executable (/proc/self/exe): {}", ec.message());
  return self;
}

// One line per run; `queue` (Slurm task -> squeue state) adds a column when not empty.
void PrintTable(const fs::path& sweep_dir, const std::vector<run::SweepRun>& runs,
                const std::vector<run::RunStatus>& status,
                const std::map<std::string, std::string>& queue = {}, bool slurm = false) {
  size_t width = 2;
  for (const run::SweepRun& r : runs) width = std::max(width, r.id.size());
  std::printf("%-*s  %-9s  %21s  %s%s\n", static_cast<int>(width), "id", "state", "env steps",
              slurm ? "slurm task            " : "", "run folder / error");
  for (size_t i = 0; i < runs.size(); ++i) {
    const run::RunStatus& s = status[i];
    int64_t steps = s.steps;
    if (s.state != run::RunState::kDone) {
      steps = std::max(steps, run::ReadLogTail(run::RunLogPath(sweep_dir, runs[i])).step);
    }
    std::string detail = s.run_dir.string();
    if (s.state == run::RunState::kFailed) {
      detail = s.exit_code ? fmt::format("exit {}: {}", *s.exit_code, s.error) : s.error;
    }
    if (s.state == run::RunState::kRunning && s.pid > 0) detail += fmt::format(" (pid {})", s.pid);
    std::string task;
    if (slurm) {
      const auto it = queue.find(s.slurm_task);
      task = fmt::format("{:<22}", s.slurm_task.empty() ? "-"
                                   : s.slurm_task + " " + (it == queue.end() ? "ended" : it->second));
    }
    std::printf("%-*s  %-9s  %10lld/%-10lld  %s%s\n", static_cast<int>(width), runs[i].id.c_str(),
                std::string(run::RunStateName(s.state)).c_str(), static_cast<long long>(steps),
                static_cast<long long>(runs[i].max_steps), task.c_str(), detail.c_str());
  }
}

int ShowStatus(const fs::path& dir) {
  const std::optional<run::Manifest> manifest = run::ReadManifest(dir);
  if (!manifest) {
    core::Fail(core::ErrorKind::kUsage, "--status {}: no sweep there (no {})", dir.string(),
               run::ManifestPath(dir).string());
  }
  const std::vector<run::RunStatus> status = run::CurrentStatus(manifest->runs, manifest, false);
  std::set<std::string> jobs;
  for (const run::RunStatus& s : status) {
    if (!s.slurm_task.empty()) jobs.insert(s.slurm_task.substr(0, s.slurm_task.find('_')));
  }
  const std::map<std::string, std::string> queue = run::SlurmQueueStates({jobs.begin(), jobs.end()});
  PrintTable(dir, manifest->runs, status, queue, !jobs.empty());
  return 0;
}

}  // namespace

int RunSweepCommand(const SweepArgs& args) {
  if (!args.status_dir.empty()) return ShowStatus(args.status_dir);
  run::SweepSpec spec;
  if (!args.file.empty()) run::LoadSweepFile(args.file, spec);
  if (!args.algos.empty()) spec.algos = run::ParseNameList(args.algos, "--algos");
  if (!args.envs.empty()) spec.envs = run::ParseNameList(args.envs, "--envs");
  if (!args.seeds.empty()) spec.seeds = run::ParseSeedList(args.seeds, "--seeds");
  for (const std::string& s : args.set) spec.SetKey(run::ParseSetFlag(s));
  core::ThreadPool::RequireValidThreadCount("--threads-per-run", args.threads_per_run);
  const std::vector<run::SweepRun> runs = run::ExpandSweep(spec, args.threads_per_run);
  const fs::path out = args.out ? fs::path(*args.out)
                       : fs::path("sweeps") / (args.file.empty() ? "sweep" : fs::path(args.file).stem());
  core::RequireOutputFolder("--out", out);
  if (args.executor == "slurm") {
    run::SlurmOptions options{.pbac = ThisExecutable(),
                              .sweep_dir = out,
                              .jobs = args.jobs_given ? args.jobs : 0,
                              .threads_per_run = args.threads_per_run,
                              .partition = args.partition,
                              .time_limit = args.time_limit,
                              .sbatch_lines = args.sbatch_lines,
                              .retry_failed = args.retry_failed,
                              .dry_run = args.dry_run};
    return run::SubmitSweepToSlurm(spec.ToJson(), runs, options);
  }
  if (args.dry_run) {
    const std::optional<run::Manifest> previous = run::ReadManifest(out);
    std::printf("sweep %s: %zu runs (nothing is started or written)\n", out.string().c_str(), runs.size());
    PrintTable(out, runs, run::CurrentStatus(runs, previous, args.retry_failed));
    return 0;
  }
  run::LocalOptions options{.pbac = ThisExecutable(),
                            .sweep_dir = out,
                            .jobs = args.jobs,
                            .threads_per_run = args.threads_per_run,
                            .retry_failed = args.retry_failed,
                            .progress_every_s = args.progress_every_s};
  return run::RunSweepLocally(spec.ToJson(), runs, options);
}

}  // namespace pbac::app
