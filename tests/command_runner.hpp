// Test support for the tests that run the `lander` executable: a scratch directory removed at the
// end, a small tmpfs (a full disk), and a shell command line run with its stdout, stderr and exit
// status captured.
#pragma once
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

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

// The names in a directory, sorted: to see that no temporary is left.
inline std::vector<std::string> names_in(const std::filesystem::path& dir) {
  std::vector<std::string> out;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) out.push_back(entry.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

// A tmpfs of `size` (mount's size=, e.g. "600k") on the existing directory `at`, unmounted at the
// end: a disk that fills up. Mounting needs root; `mounted` says whether it happened.
struct MountedTmpfs {
  std::filesystem::path at;
  bool mounted;
  MountedTmpfs(std::filesystem::path dir, const std::string& size)
      : at(std::move(dir)), mounted(::geteuid() == 0 && ::mount("tmpfs", at.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0) {}
  ~MountedTmpfs() {
    if (mounted) ::umount2(at.c_str(), MNT_DETACH);
  }
  MountedTmpfs(const MountedTmpfs&) = delete;
  MountedTmpfs& operator=(const MountedTmpfs&) = delete;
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
