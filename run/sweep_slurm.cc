#include "run/sweep_slurm.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "run/sweep_state.h"

namespace pbac::run {
namespace {

namespace fs = std::filesystem;

struct Output {
  int exit_code = 0;
  std::string text;  // stdout and stderr together
};

// Runs argv[0] (looked up on PATH) and returns its exit code and output.
Output Capture(const std::vector<std::string>& argv_text) {
  int pipe_fd[2];
  if (::pipe(pipe_fd) != 0) core::Fail(core::ErrorKind::kIo, "pipe: {}", std::strerror(errno));
  std::vector<std::string> text = argv_text;
  std::vector<char*> argv;
  for (std::string& a : text) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) core::Fail(core::ErrorKind::kIo, "cannot start {}: {}", argv_text[0], std::strerror(errno));
  if (pid == 0) {
    ::dup2(pipe_fd[1], STDOUT_FILENO);
    ::dup2(pipe_fd[1], STDERR_FILENO);
    ::close(pipe_fd[0]);
    ::close(pipe_fd[1]);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(pipe_fd[1]);
  Output out;
  char buffer[4096];
  for (ssize_t n; (n = ::read(pipe_fd[0], buffer, sizeof(buffer))) != 0;) {
    if (n < 0) {
      if (errno == EINTR) continue;
      break;
    }
    out.text.append(buffer, static_cast<size_t>(n));
  }
  ::close(pipe_fd[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
  out.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  if (out.exit_code == 127 && out.text.empty()) {
    core::Fail(core::ErrorKind::kIo, "cannot run {}: is Slurm installed here (sbatch, squeue on PATH)?",
               argv_text[0]);
  }
  return out;
}

std::string LastLine(const std::string& text) {
  std::string last, line;
  std::istringstream in(text);
  while (std::getline(in, line)) {
    if (!line.empty()) last = line;
  }
  return last;
}

std::string JobOf(const std::string& task) { return task.substr(0, task.find('_')); }

void WriteScript(const fs::path& path, const std::string& text) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  std::ofstream out(path, std::ios::trunc);
  out << text;
  out.flush();
  if (!out) core::Fail(core::ErrorKind::kIo, "cannot write {}", path.string());
  fs::permissions(path, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add, ec);
}

}  // namespace

std::map<std::string, std::string> SlurmQueueStates(const std::vector<std::string>& job_ids) {
  std::map<std::string, std::string> states;
  if (job_ids.empty()) return states;
  std::string list;
  for (const std::string& j : job_ids) {
    if (!list.empty()) list += ',';
    list += j;
  }
  const Output out = Capture({"squeue", "-h", "-r", "-j", list, "-o", "%i %T"});
  if (out.exit_code != 0) {
    // Jobs that left the queue long ago are unknown to squeue: nothing of them is queued.
    if (out.text.find("Invalid job id") != std::string::npos) return states;
    core::Fail(core::ErrorKind::kIo, "squeue failed (exit {}): {}", out.exit_code, LastLine(out.text));
  }
  std::istringstream in(out.text);
  std::string task, state;
  while (in >> task >> state) states[task] = state;
  return states;
}

int SubmitSweepToSlurm(const nlohmann::json& spec, const std::vector<SweepRun>& runs,
                       const SlurmOptions& o) {
  const std::optional<Manifest> previous = ReadManifest(o.sweep_dir);
  if (previous) RequireSameOrLargerGrid(*previous, runs, o.sweep_dir);
  Manifest manifest{spec, o.threads_per_run, runs, CurrentStatus(runs, previous, o.retry_failed)};

  // What the earlier submissions left: tasks still queued (refused: two writers), and tasks that
  // ended with an error (failed, like a local run, unless retried).
  std::set<std::string> jobs;
  for (const RunStatus& s : manifest.status) {
    if (!s.slurm_task.empty()) jobs.insert(JobOf(s.slurm_task));
  }
  const std::map<std::string, std::string> queued = SlurmQueueStates({jobs.begin(), jobs.end()});
  for (size_t i = 0; i < runs.size(); ++i) {
    RunStatus& s = manifest.status[i];
    if (s.slurm_task.empty()) continue;
    if (const auto it = queued.find(s.slurm_task); it != queued.end()) {
      core::Fail(core::ErrorKind::kUsage,
                 "run {} is still in the Slurm queue as {} ({}): wait for the sweep's job {} to "
                 "finish, or cancel it (scancel {}), before submitting the sweep again",
                 runs[i].id, s.slurm_task, it->second, JobOf(s.slurm_task), JobOf(s.slurm_task));
    }
    if (s.state == RunState::kDone || s.state == RunState::kFailed || o.retry_failed) continue;
    const LogTail tail = ReadLogTail(RunLogPath(o.sweep_dir, runs[i]));
    if (tail.error.starts_with("pbac: ")) {
      s.state = RunState::kFailed;
      s.error = tail.error;
    }
  }

  std::vector<size_t> to_run;
  for (size_t i = 0; i < runs.size(); ++i) {
    const RunState st = manifest.status[i].state;
    if (st == RunState::kPending || st == RunState::kResumable) to_run.push_back(i);
  }
  if (to_run.empty()) {
    if (!o.dry_run) WriteManifest(o.sweep_dir, manifest);
    std::fprintf(stderr, "pbac sweep: nothing to submit: of %zu runs none is pending or resumable "
                 "(pbac sweep --status %s)\n", runs.size(), o.sweep_dir.string().c_str());
    return 0;
  }

  const fs::path sweep_dir = fs::absolute(o.sweep_dir).lexically_normal();
  int submission = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(sweep_dir / "slurm", ec)) {
    submission += entry.path().extension() == ".sbatch";
  }
  const fs::path script = sweep_dir / "slurm" / fmt::format("sweep_{}.sbatch", submission);
  std::string text = "#!/bin/bash\n";
  text += fmt::format("# pbac sweep {}: {} run(s) as one job array, written by `pbac sweep --executor "
                      "slurm`.\n", sweep_dir.string(), to_run.size());
  text += fmt::format("#SBATCH --job-name=pbac-{}\n", sweep_dir.filename().string());
  text += fmt::format("#SBATCH --array=0-{}{}\n", to_run.size() - 1,
                      o.jobs > 0 ? fmt::format("%{}", o.jobs) : "");
  text += fmt::format("#SBATCH --cpus-per-task={}\n", o.threads_per_run);
  text += "#SBATCH --signal=B:TERM@120\n#SBATCH --requeue\n#SBATCH --open-mode=append\n";
  text += fmt::format("#SBATCH --output={}/slurm-%A_%a.out\n", (sweep_dir / "logs").string());
  text += fmt::format("#SBATCH --chdir={}\n", fs::current_path().string());
  if (!o.partition.empty()) text += fmt::format("#SBATCH --partition={}\n", o.partition);
  if (!o.time_limit.empty()) text += fmt::format("#SBATCH --time={}\n", o.time_limit);
  for (const std::string& line : o.sbatch_lines) text += fmt::format("#SBATCH {}\n", line);
  text +=
      "# Task i execs run i's `pbac train ... --resume`, so that pbac itself is the batch shell:\n"
      "# the time-limit warning (B:TERM, 120 s before) and a requeue's SIGTERM reach it once; it\n"
      "# checkpoints and exits 143, and a restarted task continues from that checkpoint.\n"
      "case \"${SLURM_ARRAY_TASK_ID:?not a Slurm array task}\" in\n";
  for (size_t k = 0; k < to_run.size(); ++k) {
    const size_t i = to_run[k];
    const std::vector<std::string> args = TrainArgs(runs[i], manifest.status[i]);
    std::string quoted;
    for (const std::string& a : args) {
      if (!quoted.empty()) quoted += ' ';
      quoted += core::ShellQuote(a);
    }
    text += fmt::format("  {}) log={}; args=({}) ;;  # {}\n", k,
                        core::ShellQuote(fs::absolute(RunLogPath(o.sweep_dir, runs[i])).lexically_normal().string()),
                        quoted, runs[i].id);
  }
  text += "  *) echo \"pbac sweep: no run for array task $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;\nesac\n";
  text += "mkdir -p \"$(dirname \"$log\")\"\n";
  text += fmt::format("echo \"{}$(date -u +%FT%TZ) slurm task ${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}} "
                      "restart ${{SLURM_RESTART_COUNT:-0}}\" >> \"$log\"\n", kAttemptHeader);
  text += fmt::format("exec {} \"${{args[@]}}\" >> \"$log\" 2>&1\n", core::ShellQuote(o.pbac.string()));
  WriteScript(script, text);
  fs::create_directories(sweep_dir / "logs", ec);  // Slurm opens --output there before the task runs
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot create {}: {}", (sweep_dir / "logs").string(), ec.message());
  if (o.dry_run) {
    std::printf("wrote %s: %zu array task(s); submit it with: sbatch %s\n", script.string().c_str(),
                to_run.size(), script.string().c_str());
    return 0;
  }
  const Output out = Capture({"sbatch", "--parsable", script.string()});
  const std::string id_line = LastLine(out.text);
  const std::string job = id_line.substr(0, id_line.find(';'));
  if (out.exit_code != 0 || job.empty() || job.find_first_not_of("0123456789") != std::string::npos) {
    core::Fail(core::ErrorKind::kIo, "sbatch {} failed (exit {}): {}", script.string(), out.exit_code,
               LastLine(out.text));
  }
  for (size_t k = 0; k < to_run.size(); ++k) {
    RunStatus& s = manifest.status[to_run[k]];
    s.slurm_task = fmt::format("{}_{}", job, k);
    s.exit_code.reset();
    s.error.clear();
    ++s.attempts;
  }
  WriteManifest(o.sweep_dir, manifest);
  std::fprintf(stderr, "pbac sweep: submitted job %s: %zu array task(s)%s (%s); follow it with "
               "pbac sweep --status %s\n", job.c_str(), to_run.size(),
               o.jobs > 0 ? fmt::format(", at most {} at once", o.jobs).c_str() : "",
               script.string().c_str(), o.sweep_dir.string().c_str());
  return 0;
}

}  // namespace pbac::run
