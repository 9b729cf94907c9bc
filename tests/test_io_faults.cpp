// Output faults that no real disk gives on demand: a failing fsync (EIO, as a dying disk or a lost
// NFS server reports it) and an interrupted or short write(2). This executable defines fsync and
// write itself; the dynamic linker binds every call in the process to them, lander_learn's too, so
// a test chooses which call fails. With no fault armed they are the system calls.
#include <catch2/catch.hpp>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <string>
#include <vector>

#include "command_runner.hpp"
#include "lander/learn/files.hpp"

namespace fs = std::filesystem;
using lander::test::names_in;

namespace {
int g_fsync_calls = 0;
int g_failing_fsync = 0;  // the 1-based fsync call that fails with EIO; 0: none
int g_write_faults = 0;   // writes of more than one byte to a file still to disturb: EINTR and a short write by turns

struct ArmedFaults {
  ArmedFaults(int failing_fsync, int write_faults) {
    g_fsync_calls = 0;
    g_failing_fsync = failing_fsync;
    g_write_faults = write_faults;
  }
  ~ArmedFaults() { g_failing_fsync = g_write_faults = 0; }
  ArmedFaults(const ArmedFaults&) = delete;
  ArmedFaults& operator=(const ArmedFaults&) = delete;
};

}  // namespace

extern "C" int fsync(int fd) {
  if (++g_fsync_calls == g_failing_fsync) {
    errno = EIO;
    return -1;
  }
  return static_cast<int>(::syscall(SYS_fsync, fd));
}

extern "C" ssize_t write(int fd, const void* data, size_t count) {
  if (fd > 2 && count > 1 && g_write_faults > 0) {
    if (g_write_faults-- % 2 == 0) {
      errno = EINTR;
      return -1;
    }
    count /= 2;
  }
  return static_cast<ssize_t>(::syscall(SYS_write, fd, data, count));
}

TEST_CASE("a failing fsync of the new file: a clear error, the old file kept, no temporary left") {
  const lander::test::TempDir dir("io-faults");
  const fs::path out = dir.path / "policy.llpb";
  lander::learn::write_file_atomically(out, "old\n");
  {
    const ArmedFaults faults(1, 0);
    CHECK_THROWS_WITH(lander::learn::write_file_atomically(out, "new\n"),
                      "cannot sync '" + out.string() + ".tmp': Input/output error");
    CHECK(g_fsync_calls == 1);
  }
  CHECK(lander::learn::read_text_file(out, lander::learn::kAnyInput) == "old\n");
  CHECK(names_in(dir.path) == std::vector<std::string>{"policy.llpb"});
}

TEST_CASE("a failing fsync of the directory after the rename is reported, not ignored") {
  const lander::test::TempDir dir("io-faults");
  const fs::path out = dir.path / "summary.json";
  const ArmedFaults faults(2, 0);
  CHECK_THROWS_WITH(lander::learn::write_file_atomically(out, "{}\n"),
                    "cannot sync '" + dir.path.string() + "': Input/output error");
  CHECK(g_fsync_calls == 2);
  // The rename happened: the file is whole, but its name may not survive a power cut, so the caller hears of it.
  CHECK(lander::learn::read_text_file(out, lander::learn::kAnyInput) == "{}\n");
}

TEST_CASE("interrupted and short writes are retried until every byte is written") {
  const lander::test::TempDir dir("io-faults");
  const fs::path out = dir.path / "episodes.csv";
  std::string content;
  for (int i = 0; i < 5000; ++i) content += std::to_string(i) + ",-1.25,landed\n";
  {
    const ArmedFaults faults(0, 12);
    lander::learn::write_file_atomically(out, content);
    CHECK(g_write_faults == 0);  // all twelve faults were met
  }
  CHECK(lander::learn::read_text_file(out, lander::learn::kAnyInput) == content);
  CHECK(names_in(dir.path) == std::vector<std::string>{"episodes.csv"});
}
