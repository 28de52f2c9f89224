#include "run/sweep_local.h"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <thread>

#include <fmt/format.h>

#include "core/error.h"
#include "core/signals.h"
#include "run/sweep_state.h"

namespace pbac::run {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;


std::string UtcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return stamp;
}

// Starts `pbac train args...` with stdout and stderr appended to `log`; returns its pid.
pid_t Launch(const fs::path& pbac, const std::vector<std::string>& args, const fs::path& log) {
  std::error_code ec;
  fs::create_directories(log.parent_path(), ec);
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) core::Fail(core::ErrorKind::kIo, "cannot open {}: {}", log.string(), std::strerror(errno));
  std::string command = pbac.string();
  for (const std::string& a : args) command += " " + a;
  const std::string header = fmt::format("{}{} {}\n", kAttemptHeader, UtcNow(), command);
  if (::write(fd, header.data(), header.size()) != static_cast<ssize_t>(header.size())) {
    const int err = errno;
    ::close(fd);
    core::Fail(core::ErrorKind::kIo, "cannot write {}: {}", log.string(), std::strerror(err));
  }
  // Everything the child needs is built before fork: between fork and exec only
  // async-signal-safe calls.
  std::vector<std::string> argv_text = {pbac.string()};
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string exec_failed = fmt::format("pbac: cannot start {}\n", pbac.string());
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fd);
    core::Fail(core::ErrorKind::kIo, "cannot start a run (fork): {}", std::strerror(err));
  }
  if (pid == 0) {
    ::setpgid(0, 0);                      // terminal signals go to the sweep only
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);   // the sweep died: checkpoint and stop
    if (::getppid() != parent) ::_exit(143);
    const int null = ::open("/dev/null", O_RDONLY);
    if (null >= 0) ::dup2(null, STDIN_FILENO);
    ::dup2(fd, STDOUT_FILENO);
    ::dup2(fd, STDERR_FILENO);
    ::execv(argv[0], argv.data());
    [[maybe_unused]] const ssize_t n = ::write(fd, exec_failed.data(), exec_failed.size());
    ::_exit(127);
  }
  ::close(fd);
  return pid;
}

std::string Duration(double seconds) {
  const auto s = static_cast<long long>(seconds);
  return fmt::format("{}:{:02d}:{:02d}", s / 3600, static_cast<int>(s / 60 % 60), static_cast<int>(s % 60));
}

struct Child {
  pid_t pid;
  size_t run;
  LogTail tail;
};

class LocalSweep {
 public:
  LocalSweep(const nlohmann::json& spec, const std::vector<SweepRun>& runs, const LocalOptions& o)
      : options_(o), terminal_(::isatty(STDERR_FILENO) != 0) {
    const std::optional<Manifest> previous = ReadManifest(o.sweep_dir);
    if (previous) RequireSameOrLargerGrid(*previous, runs, o.sweep_dir);
    manifest_ = {spec, o.threads_per_run, runs, CurrentStatus(runs, previous, o.retry_failed)};
    WriteManifest(o.sweep_dir, manifest_);
  }

  int Run() {
    std::vector<size_t> queue;
    for (size_t i = 0; i < manifest_.runs.size(); ++i) {
      const RunState s = manifest_.status[i].state;
      if (s == RunState::kPending || s == RunState::kResumable) queue.push_back(i);
    }
    std::fprintf(stderr, "pbac sweep: %zu runs, %zu to run (%d at a time, %d thread(s) each); "
                 "manifest %s\n", manifest_.runs.size(), queue.size(), options_.jobs,
                 options_.threads_per_run, ManifestPath(options_.sweep_dir).string().c_str());
    core::SignalWatch signals;
    size_t next = 0;
    int stop_signal = 0;
    while (true) {
      if (stop_signal == 0 && signals.stop_signal() != 0) {
        stop_signal = signals.stop_signal();
        for (const Child& c : children_) ::kill(c.pid, SIGTERM);
      }
      while (stop_signal == 0 && children_.size() < static_cast<size_t>(options_.jobs) &&
             next < queue.size()) {
        Start(queue[next++]);
      }
      if (children_.empty() && (stop_signal != 0 || next == queue.size())) break;
      int wstatus = 0;
      const pid_t pid = ::waitpid(-1, &wstatus, WNOHANG);
      if (pid > 0) {
        Finished(pid, wstatus);
        continue;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      Progress(false);
    }
    Progress(true);
    return Summary(stop_signal);
  }

 private:
  void Start(size_t i) {
    const SweepRun& run = manifest_.runs[i];
    RunStatus& s = manifest_.status[i];
    const std::vector<std::string> args = TrainArgs(run, s);
    const pid_t pid = Launch(options_.pbac, args, RunLogPath(options_.sweep_dir, run));
    children_.push_back({pid, i, {}});
    s.state = RunState::kRunning;
    s.pid = pid;
    s.exit_code.reset();
    s.error.clear();
    ++s.attempts;
    WriteManifest(options_.sweep_dir, manifest_);
  }

  void Finished(pid_t pid, int wstatus) {
    const auto it = std::find_if(children_.begin(), children_.end(),
                                 [&](const Child& c) { return c.pid == pid; });
    if (it == children_.end()) return;
    const size_t i = it->run;
    children_.erase(it);
    const SweepRun& run = manifest_.runs[i];
    RunStatus& s = manifest_.status[i];
    const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
    const LogTail tail = ReadLogTail(RunLogPath(options_.sweep_dir, run));
    const int attempts = s.attempts;
    s = FindRunOnDisk(run);
    s.attempts = attempts;
    const bool stopped = code == core::SignalWatch::ExitCodeFor(SIGTERM) ||
                         code == core::SignalWatch::ExitCodeFor(SIGINT);
    if (code == 0 && s.state == RunState::kDone) {
      // done
    } else if (stopped && WIFEXITED(wstatus)) {
      if (s.state != RunState::kResumable) s.state = RunState::kPending;  // stopped before a checkpoint
    } else {
      s.state = RunState::kFailed;
      s.exit_code = code;
      if (WIFSIGNALED(wstatus)) {
        s.error = fmt::format("killed by signal {} ({})", WTERMSIG(wstatus), strsignal(WTERMSIG(wstatus)));
      } else if (code == 0) {
        s.error = "exited 0 but its run folder has no summary.json that reached training.max_steps "
                  "or was solved";
      } else {
        s.error = tail.error;
      }
      std::fprintf(stderr, "%spbac sweep: run %s failed (exit %d): %s\n", terminal_ ? "\r" : "",
                   run.id.c_str(), code, s.error.c_str());
    }
    WriteManifest(options_.sweep_dir, manifest_);
  }

  void Progress(bool final_line) {
    const auto now = Clock::now();
    const double every = terminal_ ? 1.0 : options_.progress_every_s;
    if (!final_line && std::chrono::duration<double>(now - last_progress_).count() < every) return;
    last_progress_ = now;
    double sps = 0;
    for (Child& c : children_) {
      c.tail = ReadLogTail(RunLogPath(options_.sweep_dir, manifest_.runs[c.run]));
      sps += c.tail.steps_per_s;
    }
    size_t counts[5] = {};
    double remaining = 0;
    for (size_t i = 0; i < manifest_.runs.size(); ++i) {
      const RunStatus& s = manifest_.status[i];
      ++counts[static_cast<int>(s.state)];
      if (s.state == RunState::kDone || s.state == RunState::kFailed) continue;
      int64_t steps = s.steps;
      for (const Child& c : children_) {
        if (c.run == i) steps = c.tail.step;
      }
      remaining += static_cast<double>(std::max<int64_t>(0, manifest_.runs[i].max_steps - steps));
    }
    const std::string eta = sps > 0 ? Duration(remaining / sps) : "unknown";
    const std::string line = fmt::format(
        "sweep: {}/{} done, {} running, {} failed, {} left | {:.0f} env steps/s | ETA {}",
        counts[static_cast<int>(RunState::kDone)], manifest_.runs.size(),
        counts[static_cast<int>(RunState::kRunning)], counts[static_cast<int>(RunState::kFailed)],
        counts[static_cast<int>(RunState::kPending)] + counts[static_cast<int>(RunState::kResumable)],
        sps, eta);
    if (terminal_) {
      std::fprintf(stderr, "\r%s   %s", line.c_str(), final_line ? "\n" : "");
    } else {
      std::fprintf(stderr, "%s\n", line.c_str());
    }
    std::fflush(stderr);
  }

  int Summary(int stop_signal) {
    size_t done = 0, failed = 0, elsewhere = 0, left = 0;
    for (const RunStatus& s : manifest_.status) {
      done += s.state == RunState::kDone;
      failed += s.state == RunState::kFailed;
      elsewhere += s.state == RunState::kRunning;
      left += s.state == RunState::kPending || s.state == RunState::kResumable;
    }
    std::fprintf(stderr, "pbac sweep: %zu of %zu runs done, %zu failed, %zu written by other "
                 "processes, %zu left%s; manifest %s\n", done, manifest_.runs.size(), failed,
                 elsewhere, left,
                 stop_signal != 0 ? " (stopped: run the same command again to continue)"
                 : failed != 0    ? " (see each run's error and log; --retry-failed runs them again)"
                                  : "",
                 ManifestPath(options_.sweep_dir).string().c_str());
    if (stop_signal != 0) return core::SignalWatch::ExitCodeFor(stop_signal);
    return done == manifest_.runs.size() ? 0 : 1;
  }

  LocalOptions options_;
  bool terminal_;
  Manifest manifest_;
  std::vector<Child> children_;
  Clock::time_point last_progress_{};
};

}  // namespace

int RunSweepLocally(const nlohmann::json& spec, const std::vector<SweepRun>& runs,
                    const LocalOptions& options) {
  PBAC_CHECK(options.jobs >= 1 && options.threads_per_run >= 1, "jobs {} threads {}",
             options.jobs, options.threads_per_run);
  return LocalSweep(spec, runs, options).Run();
}

}  // namespace pbac::run
