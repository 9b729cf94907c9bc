// SIGINT, SIGTERM and SIGHUP (a closed terminal or ssh session; unless the process was started
// with it ignored, as nohup starts it) as a request to stop, for the life of a scope: the process is not killed, a
// flag is set that the long-running loop polls (training finishes its episodes in flight and
// checkpoints; a sweep forwards the signal to its runs). The previous handlers are restored at the
// end of the scope. With install_early() at the start of main(), no signal is lost before a scope
// begins.
#pragma once
#include <signal.h>

#include <atomic>

namespace lander::learn {

class StopSignals {
 public:
  // ignore_file_size_signal: also ignore SIGXFSZ, so that a file-size limit gives EFBIG from
  // write() (a clear error) instead of killing the process.
  explicit StopSignals(bool ignore_file_size_signal = false);
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  bool requested() const { return flag().load(); }
  // The flag itself, for loops that poll it (cleared when the scope ends).
  static const std::atomic<bool>& flag();
  // Handles the stop signals from the process's start, before any scope. A signal then ends the
  // process as before, unless the process was started with it ignored (a shell script's `&` starts
  // commands with SIGINT ignored): then it is kept, and the next scope sees it at once. Otherwise a
  // handler installed only when a scope begins would let the ignored disposition drop it.
  static void install_early();

 private:
  struct sigaction old_int_ {}, old_term_ {}, old_hup_ {}, old_xfsz_ {};
  bool xfsz_ = false;
};

}  // namespace lander::learn
