#include "apps/pbac/sweep_command.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include <fmt/format.h>

#include "core/error.h"
#include "core/parallel.h"
#include "run/sweep_local.h"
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

void PrintTable(const std::vector<run::SweepRun>& runs, const std::vector<run::RunStatus>& status) {
  size_t width = 2;
  for (const run::SweepRun& r : runs) width = std::max(width, r.id.size());
  std::printf("%-*s  %-9s  %21s  %s\n", static_cast<int>(width), "id", "state", "env steps",
              "run folder / error");
  for (size_t i = 0; i < runs.size(); ++i) {
    const run::RunStatus& s = status[i];
    std::string detail = s.run_dir.string();
    if (s.state == run::RunState::kFailed) detail = fmt::format("exit {}: {}", s.exit_code.value_or(-1), s.error);
    if (s.state == run::RunState::kRunning && s.pid > 0) detail += fmt::format(" (pid {})", s.pid);
    std::printf("%-*s  %-9s  %10lld/%-10lld  %s\n", static_cast<int>(width), runs[i].id.c_str(),
                std::string(run::RunStateName(s.state)).c_str(), static_cast<long long>(s.steps),
                static_cast<long long>(runs[i].max_steps), detail.c_str());
  }
}

int ShowStatus(const fs::path& dir) {
  const std::optional<run::Manifest> manifest = run::ReadManifest(dir);
  if (!manifest) {
    core::Fail(core::ErrorKind::kUsage, "--status {}: no sweep there (no {})", dir.string(),
               run::ManifestPath(dir).string());
  }
  PrintTable(manifest->runs, run::CurrentStatus(manifest->runs, manifest, false));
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
  const fs::path out = !args.out.empty() ? fs::path(args.out)
                       : fs::path("sweeps") / (args.file.empty() ? "sweep" : fs::path(args.file).stem());
  if (args.dry_run) {
    const std::optional<run::Manifest> previous = run::ReadManifest(out);
    std::printf("sweep %s: %zu runs (nothing is started or written)\n", out.string().c_str(), runs.size());
    PrintTable(runs, run::CurrentStatus(runs, previous, args.retry_failed));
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
