#include "core/signals.h"

#include <atomic>
#include <csignal>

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
  action.sa_flags = SA_RESTART;
  sigaction(sig, &action, previous);
}

}  // namespace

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
