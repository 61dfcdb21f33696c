#include "signals.h"

#include <csignal>

namespace tiltopt::cli {
namespace {

// Lock-free atomics are async-signal-safe to store from a handler.
std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};
static_assert(std::atomic<bool>::is_always_lock_free);
static_assert(std::atomic<int>::is_always_lock_free);

constexpr int kSignals[] = {SIGINT, SIGTERM};
struct sigaction g_previous[2];
bool g_installed[2] = {false, false};

extern "C" void OnInterrupt(int signal) {
  int none = 0;
  g_signal.compare_exchange_strong(none, signal);
  g_stop.store(true);
}

}  // namespace

InterruptGuard::InterruptGuard() {
  g_stop.store(false);
  g_signal.store(0);
  struct sigaction action = {};
  action.sa_handler = OnInterrupt;
  sigemptyset(&action.sa_mask);
  action.sa_flags = 0;  // no SA_RESTART: nothing here blocks in a restartable call
  for (int i = 0; i < 2; ++i) {
    g_installed[i] = ::sigaction(kSignals[i], &action, &g_previous[i]) == 0;
  }
}

InterruptGuard::~InterruptGuard() {
  for (int i = 0; i < 2; ++i) {
    if (g_installed[i]) ::sigaction(kSignals[i], &g_previous[i], nullptr);
    g_installed[i] = false;
  }
}

const std::atomic<bool>* InterruptGuard::flag() { return &g_stop; }
bool InterruptGuard::interrupted() { return g_stop.load(); }
int InterruptGuard::signal_number() { return g_signal.load(); }
int InterruptGuard::exit_code() {
  const int s = g_signal.load();
  return s == 0 ? 0 : 128 + s;
}

}  // namespace tiltopt::cli
