#include "core/signals.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstddef>
#include <memory>

#include "core/error.h"

namespace pbac::core {
namespace {

std::atomic<int> g_stop_signal{0};
std::atomic<int> g_checkpoint_requests{0};
std::atomic<bool> g_installed{false};
struct sigaction g_previous_term, g_previous_int, g_previous_usr1;

static_assert(std::atomic<int>::is_always_lock_free, "signal flags must be lock-free");

extern "C" void HandleStop(int sig) {
  int expected = 0;
  if (!g_stop_signal.compare_exchange_strong(expected, sig)) {
    // Second stop signal: give up on the graceful path.
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
}

extern "C" void HandleCheckpoint(int /*sig*/) { g_checkpoint_requests.fetch_add(1); }

void Install(int sig, void (*handler)(int), struct sigaction* previous) {
  struct sigaction action {};
  action.sa_handler = handler;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART | SA_ONSTACK;
  sigaction(sig, &action, previous);
}

// One thread's alternate signal stack. It is switched off before its memory is released, so a
// signal arriving as the thread ends never lands in freed memory.
class AlternateSignalStack {
 public:
  AlternateSignalStack() {
    stack_t current{};
    if (sigaltstack(nullptr, &current) == 0 && !(current.ss_flags & SS_DISABLE)) return;
    size_t size = size_t{64} << 10;
#ifdef _SC_SIGSTKSZ
    // The kernel's minimum for this CPU's register state (AVX-512 frames are several KiB).
    if (const long minimum = sysconf(_SC_SIGSTKSZ); minimum > 0) {
      size = std::max(size, 4 * static_cast<size_t>(minimum));
    }
#endif
    memory_ = std::make_unique<std::byte[]>(size);
    stack_t stack{};
    stack.ss_sp = memory_.get();
    stack.ss_size = size;
    if (sigaltstack(&stack, nullptr) != 0) {
      const int error = errno;
      memory_.reset();
      Fail(ErrorKind::kInternal, "sigaltstack refused a {}-byte alternate signal stack (errno {})",
           size, error);
    }
  }
  ~AlternateSignalStack() {
    if (!memory_) return;
    stack_t off{};
    off.ss_flags = SS_DISABLE;
    sigaltstack(&off, nullptr);
  }
  AlternateSignalStack(const AlternateSignalStack&) = delete;
  AlternateSignalStack& operator=(const AlternateSignalStack&) = delete;

 private:
  std::unique_ptr<std::byte[]> memory_;  // null when the thread had a stack of its own
};

}  // namespace

void UseAlternateSignalStack() {
  thread_local const AlternateSignalStack stack;
  (void)stack;
}

SignalWatch::SignalWatch() {
  PBAC_CHECK(!g_installed.exchange(true), "only one SignalWatch at a time");
  g_stop_signal = 0;
  g_checkpoint_requests = 0;
  Install(SIGTERM, HandleStop, &g_previous_term);
  Install(SIGINT, HandleStop, &g_previous_int);
  Install(SIGUSR1, HandleCheckpoint, &g_previous_usr1);
}

SignalWatch::~SignalWatch() {
  sigaction(SIGTERM, &g_previous_term, nullptr);
  sigaction(SIGINT, &g_previous_int, nullptr);
  sigaction(SIGUSR1, &g_previous_usr1, nullptr);
  g_installed = false;
}

int SignalWatch::stop_signal() const { return g_stop_signal.load(); }

bool SignalWatch::checkpoint_requested() {
  int pending = g_checkpoint_requests.load();
  while (pending > 0) {
    if (g_checkpoint_requests.compare_exchange_weak(pending, 0)) return true;
  }
  return false;
}

}  // namespace pbac::core
