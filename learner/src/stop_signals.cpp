#include "lander/learn/stop_signals.hpp"

namespace lander::learn {

namespace {
std::atomic<bool> g_stop_requested{false};
extern "C" void on_stop_signal(int) { g_stop_requested.store(true); }
}  // namespace

StopSignals::StopSignals(bool ignore_file_size_signal) : xfsz_(ignore_file_size_signal) {
  g_stop_requested = false;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_int_);
  sigaction(SIGTERM, &sa, &old_term_);
  if (xfsz_) {
    struct sigaction ignore {};
    ignore.sa_handler = SIG_IGN;
    sigemptyset(&ignore.sa_mask);
    sigaction(SIGXFSZ, &ignore, &old_xfsz_);
  }
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
  if (xfsz_) sigaction(SIGXFSZ, &old_xfsz_, nullptr);
}

const std::atomic<bool>& StopSignals::flag() { return g_stop_requested; }

}  // namespace lander::learn
