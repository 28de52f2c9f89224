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
//
// The handlers run on the interrupted thread's alternate signal stack where it has one
// (SA_ONSTACK; see UseAlternateSignalStack).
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

// Gives the calling thread an alternate signal stack (sigaltstack, 64 KiB or more) unless it
// already has one, kept until the thread ends; idempotent and cheap after the first call.
// Handlers installed with SA_ONSTACK (SignalWatch's, and CPython's since 3.10) then never write
// their frame where the interrupted code's stack pointer points. Code that points the stack
// pointer elsewhere (oneDNN's JIT GEMM kernels point it at their heap workspace) calls this on
// every thread that runs it. Throws core::Error(kInternal) if the kernel refuses the stack.
void UseAlternateSignalStack();

}  // namespace pbac::core
