// Cooperative handling of SIGTERM, SIGINT and SIGUSR1 for long runs.
//
//   core::SignalWatch watch;                      // installs the handlers, restores on exit
//   while (training) {
//     ...one iteration...
//     if (watch.checkpoint_requested()) SaveCheckpoint();          // SIGUSR1: save, go on
//     if (const int sig = watch.stop_signal()) { SaveCheckpoint(); return ExitCodeFor(sig); }
//   }
//
// The handlers only set lock-free atomic flags (async-signal-safe); the loop polls them at safe
// points, so a checkpoint is never taken from a half-updated state. A second SIGINT or SIGTERM
// while the first is being handled restores the default action and re-raises it (the user can
// always kill a stuck run with a second Ctrl-C). One SignalWatch at a time per process.
#pragma once

namespace pbac::core {

class SignalWatch {
 public:
  SignalWatch();
  ~SignalWatch();
  SignalWatch(const SignalWatch&) = delete;
  SignalWatch& operator=(const SignalWatch&) = delete;

  // SIGTERM or SIGINT once received (the first one), else 0.
  int stop_signal() const;
  // True once per SIGUSR1 received since the last call.
  bool checkpoint_requested();

  // The shell convention: 128 + signal number (SIGTERM 143, SIGINT 130).
  static int ExitCodeFor(int signal) { return 128 + signal; }
};

}  // namespace pbac::core
