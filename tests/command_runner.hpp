// Test support for the tests that run the `lander` executable: a scratch directory removed at the
// end, and a shell command line run with its stdout, stderr and exit status captured.
#pragma once
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "lander/learn/experiment.hpp"
#include "lander/learn/files.hpp"

namespace lander::test {

struct TempDir {
  std::filesystem::path path;
  explicit TempDir(const std::string& name)
      : path(std::filesystem::temp_directory_path() / ("lander-test-" + name + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

struct Ran {
  int status = -1;
  std::string out, err;
};

// Runs a shell command line with stdin from /dev/null; stdout and stderr go through files in
// `scratch`. The status is the exit code, or 128 + the signal that ended it.
inline Ran sh(const std::string& command, const std::filesystem::path& scratch) {
  const std::filesystem::path out = scratch / "cmd.out", err = scratch / "cmd.err";
  const std::string line = "(" + command + ") >" + learn::shell_quote(out.string()) + " 2>" +
                           learn::shell_quote(err.string()) + " </dev/null";
  const int raw = std::system(line.c_str());
  Ran r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  r.out = learn::read_text_file(out);
  r.err = learn::read_text_file(err);
  return r;
}

}  // namespace lander::test
