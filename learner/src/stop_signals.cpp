#include "lander/learn/stop_signals.hpp"

#include "lander/learn/files.hpp"

namespace lander::learn {

namespace {
std::atomic<bool> g_stop_requested{false};
std::atomic<bool> g_in_scope{false};
// How the process was started to treat SIGINT, SIGTERM and SIGHUP (install_early). A SIGHUP
// started ignored (nohup) stays ignored: no handler is installed for it.
volatile sig_atomic_t g_int_ignored = 0, g_term_ignored = 0, g_hup_ignored = 0;

extern "C" void on_stop_signal(int sig) {
  const sig_atomic_t started_ignored = sig == SIGINT ? g_int_ignored : sig == SIGTERM ? g_term_ignored : 0;
  if (!g_in_scope.load() && started_ignored == 0) {
    // Before any scope, a signal the process was not started to ignore ends it, as it would have
    // without the early handler, and no temporary file of an output stays behind.
    remove_temporaries_on_signal();
    ::signal(sig, SIG_DFL);
    ::raise(sig);  // delivered when the handler returns
    return;
  }
  // In a scope, or kept for the one to come: started with the signal ignored (a script's `&`),
  // the process still takes it as a request to stop, as it does once a scope has begun.
  g_stop_requested.store(true);
}

void install(int sig, struct sigaction* old) {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(sig, &sa, old);
}
}  // namespace

void StopSignals::install_early() {
  // The inherited dispositions first: the handler consults them from the moment it is installed.
  struct sigaction inherited {};
  sigaction(SIGINT, nullptr, &inherited);
  g_int_ignored = inherited.sa_handler == SIG_IGN;
  sigaction(SIGTERM, nullptr, &inherited);
  g_term_ignored = inherited.sa_handler == SIG_IGN;
  sigaction(SIGHUP, nullptr, &inherited);
  g_hup_ignored = inherited.sa_handler == SIG_IGN;
  install(SIGINT, nullptr);
  install(SIGTERM, nullptr);
  if (g_hup_ignored == 0) install(SIGHUP, nullptr);
}

StopSignals::StopSignals(bool ignore_file_size_signal) : xfsz_(ignore_file_size_signal) {
  // The flag is not cleared here: a signal that came before the scope (install_early) is its stop request.
  install(SIGINT, &old_int_);
  install(SIGTERM, &old_term_);
  if (g_hup_ignored == 0) install(SIGHUP, &old_hup_);
  g_in_scope = true;
  if (xfsz_) {
    struct sigaction ignore {};
    ignore.sa_handler = SIG_IGN;
    sigemptyset(&ignore.sa_mask);
    sigaction(SIGXFSZ, &ignore, &old_xfsz_);
  }
}

StopSignals::~StopSignals() {
  g_in_scope = false;
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
  if (g_hup_ignored == 0) sigaction(SIGHUP, &old_hup_, nullptr);
  if (xfsz_) sigaction(SIGXFSZ, &old_xfsz_, nullptr);
  g_stop_requested = false;  // answered by this scope; the next one starts afresh
}

const std::atomic<bool>& StopSignals::flag() { return g_stop_requested; }

}  // namespace lander::learn
