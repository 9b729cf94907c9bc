// Crash safety of `lander train` (docs/reliability.md), run against the real executable: killed with
// SIGKILL at random moments and resumed, a single-worker run ends byte for byte where an
// uninterrupted one does, and no reader ever sees a half-written checkpoint; a full disk (a file-size
// limit, or a tiny tmpfs when running as root) stops the run with a clear error and leaves the
// previous checkpoint intact and resumable.
#include <catch2/catch.hpp>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "command_runner.hpp"
#include "lander/fw/rng.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/trainer.hpp"

#ifndef LANDER_EXE
#error "LANDER_EXE must name the lander executable"
#endif

using namespace lander;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// A scratch directory per test case, removed at the end: run directories and the logs of every
// lander invocation (stdout and stderr) go in it.
struct Scratch {
  fs::path root;
  explicit Scratch(const std::string& name)
      : root(fs::temp_directory_path() / ("lander-crash-" + name + "-" + std::to_string(::getpid()))) {
    fs::remove_all(root);
    fs::create_directories(root / "logs");
  }
  ~Scratch() {
    std::error_code ignored;
    fs::remove_all(root, ignored);
  }
  fs::path operator/(const std::string& name) const { return root / name; }
  fs::path log(const std::string& name) const { return root / "logs" / name; }
};

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// How a child starts, besides its arguments.
struct Start {
  rlim_t fsize_limit = 0;       // RLIMIT_FSIZE: writes beyond it fail with EFBIG, as on a full disk
  rlim_t memory_limit = 0;      // RLIMIT_AS: an unbounded read ends in std::bad_alloc, not in a machine out of memory
  bool sigint_ignored = false;  // as a shell script's `&` starts a command
  bool sighup_ignored = false;  // as nohup starts a command
};

// Starts LANDER_EXE with `args`, stdout and stderr to files. Only async-signal-safe calls between
// fork and exec: the test has a watcher thread running.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log, const Start& start = {}) {
  std::vector<std::string> full = {LANDER_EXE};
  full.insert(full.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : full) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string out = log.string() + ".out", err = log.string() + ".err";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    if (start.fsize_limit != 0) {
      const rlimit rl{start.fsize_limit, start.fsize_limit};
      if (::setrlimit(RLIMIT_FSIZE, &rl) != 0) ::_exit(126);
    }
    if (start.memory_limit != 0) {
      const rlimit rl{start.memory_limit, start.memory_limit};
      if (::setrlimit(RLIMIT_AS, &rl) != 0) ::_exit(126);
    }
    // Each disposition set either way, and nothing blocked, so that the test runs the same however
    // the suite itself was started (under nohup, a CI runner that ignores SIGINT, ...).
    ::signal(SIGINT, start.sigint_ignored ? SIG_IGN : SIG_DFL);
    ::signal(SIGHUP, start.sighup_ignored ? SIG_IGN : SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    const int fo = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int fe = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fo < 0 || fe < 0) ::_exit(126);
    ::dup2(fo, 1);
    ::dup2(fe, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Waits for the child (at most `limit`, then kills it: a hang is a failure too).
int wait_exit(pid_t pid, Clock::duration limit = std::chrono::minutes(2)) {
  const auto deadline = Clock::now() + limit;
  int status = 0;
  while (true) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    REQUIRE(r >= 0);
    if (r == pid) break;
    if (Clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      FAIL("lander did not finish within " << std::chrono::duration_cast<std::chrono::seconds>(limit).count() << " s");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

struct Result {
  int code;
  std::string err, out;
};
Result run(const std::vector<std::string>& args, const fs::path& log, const Start& start = {},
           Clock::duration limit = std::chrono::minutes(2)) {
  const int code = wait_exit(spawn(args, log, start), limit);
  return {code, read_bytes(log.string() + ".err"), read_bytes(log.string() + ".out")};
}

std::vector<std::string> train_args(const fs::path& dir, std::uint64_t episodes, int hash_bits, int every, int workers = 1) {
  return {"train", "--out", dir.string(), "--episodes", std::to_string(episodes), "--seed", "5", "--hash-bits",
          std::to_string(hash_bits), "--checkpoint-every", std::to_string(every), "--workers", std::to_string(workers),
          "--quiet"};
}
std::vector<std::string> resume_args(const fs::path& dir) { return {"train", "--out", dir.string(), "--resume", "--quiet"}; }

// A complete, self-consistent checkpoint of the run in `dir`: it loads (magic, version, options
// fingerprint, sizes, CRC, no trailing bytes), and the episode log holds at least the rows it covers.
learn::CheckpointInfo check_checkpoint(const fs::path& dir) {
  learn::Trainer trainer(learn::load_run_options(dir));
  const learn::CheckpointInfo info = learn::read_checkpoint(dir / "checkpoint", trainer);
  const std::string csv = read_bytes(dir / "episodes.csv");
  REQUIRE(csv.size() >= info.csv_bytes);
  REQUIRE(learn::parse_episodes_csv(csv.substr(0, info.csv_bytes), info.episodes).size() == info.episodes);
  return info;
}

// Reads the checkpoint over and over while runs go on, as a tool copying it at any moment would:
// every read must find a whole checkpoint (the rename replaces it atomically; the old inode stays
// readable). Counts the reads; keeps the first failure.
class CheckpointWatcher {
 public:
  explicit CheckpointWatcher(fs::path dir) : dir_(std::move(dir)), thread_([this] { loop(); }) {}
  ~CheckpointWatcher() { stop(); }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  int reads() const { return reads_; }
  const std::string& failure() const { return failure_; }

 private:
  void loop() {
    std::unique_ptr<learn::Trainer> trainer;
    while (!stop_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(3));
      if (!fs::exists(dir_ / "checkpoint")) continue;
      try {
        if (!trainer) trainer = std::make_unique<learn::Trainer>(learn::load_run_options(dir_));
        learn::read_checkpoint(dir_ / "checkpoint", *trainer);
        ++reads_;
      } catch (const std::exception& e) {
        if (failure_.empty()) failure_ = e.what();
      }
    }
  }
  fs::path dir_;
  std::atomic<bool> stop_{false};
  std::atomic<int> reads_{0};
  std::string failure_;
  std::thread thread_;
};

struct KillStats {
  int kills = 0, with_checkpoint = 0, with_tmp = 0, finished_before_kill = 0;
  std::uint64_t rows_dropped = 0;  // rows written after the last checkpoint, lost to the kill
};

// Starts the run, kills it `kills` times at random moments (seeded), checks what each kill left and
// resumes; then lets the last resume finish.
KillStats kill_and_resume(const Scratch& scratch, const fs::path& dir, const std::vector<std::string>& fresh, int kills,
                          double typical_seconds, std::uint64_t seed) {
  KillStats s;
  fw::Rng rng(seed);
  for (int k = 0; k < kills; ++k) {
    // A fresh start until config.json exists (a kill before it leaves nothing to resume).
    std::vector<std::string> args = fresh;
    if (fs::exists(dir / "config.json")) {
      args = resume_args(dir);
    } else if (fs::exists(dir)) {
      args.push_back("--force");
    }
    const pid_t pid = spawn(args, scratch.log("kill" + std::to_string(k)));
    std::this_thread::sleep_for(std::chrono::duration<double>(rng.uniform(0.02, 0.12) * typical_seconds));
    ::kill(pid, SIGKILL);
    const int code = wait_exit(pid);
    if (code != 128 + SIGKILL) {  // finished before the kill came
      REQUIRE(code == 0);
      ++s.finished_before_kill;
      break;
    }
    ++s.kills;
    s.with_tmp += fs::exists(dir / "checkpoint.tmp");
    if (fs::exists(dir / "checkpoint")) {
      ++s.with_checkpoint;
      const learn::CheckpointInfo info = check_checkpoint(dir);
      const std::string csv = read_bytes(dir / "episodes.csv");
      s.rows_dropped += static_cast<std::uint64_t>(std::count(csv.begin() + static_cast<std::ptrdiff_t>(info.csv_bytes), csv.end(), '\n'));
    }
  }
  const std::vector<std::string> last = fs::exists(dir / "config.json") ? resume_args(dir) : fresh;
  const Result r = run(last, scratch.log("final"));
  INFO(r.err);
  REQUIRE(r.code == 0);
  return s;
}

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

TEST_CASE("SIGKILL at random moments: every resume continues the run, the result equals an uninterrupted one",
          "[crash]") {
  const Scratch scratch("kill");
  const fs::path ref = scratch / "ref", dir = scratch / "killed";
  constexpr std::uint64_t kEpisodes = 4000;
  const auto t0 = Clock::now();
  REQUIRE(run(train_args(ref, kEpisodes, 14, 100), scratch.log("ref")).code == 0);
  const double reference_seconds = seconds_since(t0);

  const auto t1 = Clock::now();
  CheckpointWatcher watcher(dir);
  const KillStats s = kill_and_resume(scratch, dir, train_args(dir, kEpisodes, 14, 100), 8, reference_seconds, 20240615);
  watcher.stop();
  std::printf("crash: uninterrupted %.2f s; %d SIGKILLs (%d after a checkpoint, %d during a checkpoint write, %llu "
              "episode rows dropped and redone), %d finished first; %.2f s in all; %d checkpoint reads during the "
              "runs, all whole\n",
              reference_seconds, s.kills, s.with_checkpoint, s.with_tmp, static_cast<unsigned long long>(s.rows_dropped),
              s.finished_before_kill, seconds_since(t1), watcher.reads());
  INFO(watcher.failure());
  CHECK(watcher.failure().empty());
  CHECK(watcher.reads() > 0);
  CHECK(s.kills >= 4);
  CHECK(s.with_checkpoint >= 1);
  // Single worker: bit-reproducible, so byte-identical files.
  CHECK(read_bytes(dir / "episodes.csv") == read_bytes(ref / "episodes.csv"));
  CHECK(read_bytes(dir / "checkpoint") == read_bytes(ref / "checkpoint"));
  CHECK(read_bytes(dir / "config.json") == read_bytes(ref / "config.json"));
  CHECK(fs::exists(dir / "summary.json"));
  CHECK(!fs::exists(dir / "checkpoint.tmp"));
}

TEST_CASE("SIGINT, SIGTERM and SIGHUP: a checkpoint, exit 130, and the resumed run equals an uninterrupted one", "[crash]") {
  const Scratch scratch("term");
  const fs::path ref = scratch / "ref", dir = scratch / "run";
  constexpr std::uint64_t kEpisodes = 2000;
  const auto t0 = Clock::now();
  REQUIRE(run(train_args(ref, kEpisodes, 14, 100), scratch.log("ref")).code == 0);
  const double reference_seconds = seconds_since(t0);
  int stopped = 0;
  // SIGHUP: the terminal or ssh session the run was started from closed.
  for (const int sig : {SIGTERM, SIGINT, SIGHUP}) {
    const std::vector<std::string> args = fs::exists(dir / "config.json") ? resume_args(dir) : train_args(dir, kEpisodes, 14, 100);
    const pid_t pid = spawn(args, scratch.log(std::string("signal") + std::to_string(sig)));
    std::this_thread::sleep_for(std::chrono::duration<double>(0.25 * reference_seconds));
    ::kill(pid, sig);
    const int code = wait_exit(pid);
    if (code == 0) break;  // finished before the signal
    CHECK(code == 130);
    ++stopped;
    CHECK(!fs::exists(dir / "checkpoint.tmp"));
    const learn::CheckpointInfo info = check_checkpoint(dir);
    CHECK(info.csv_bytes == fs::file_size(dir / "episodes.csv"));  // the episodes in flight were logged
    CHECK(info.episodes < kEpisodes);
  }
  CHECK(stopped >= 1);
  REQUIRE(run(resume_args(dir), scratch.log("resumed")).code == 0);
  CHECK(read_bytes(dir / "episodes.csv") == read_bytes(ref / "episodes.csv"));
  CHECK(read_bytes(dir / "checkpoint") == read_bytes(ref / "checkpoint"));
}

TEST_CASE("SIGINT, SIGTERM or SIGHUP ending fly or replay leaves no temporary, and the earlier output as it was", "[crash]") {
  const Scratch scratch("outputs-on-signal");
  const std::string policy = (fs::path(LANDER_GOLDEN_DIR) / "policy_h15.llpb").string();
  const fs::path trace = scratch / "trace.csv", tmp = scratch / "trace.csv.tmp";
  std::ofstream(trace) << "the earlier trace\n";
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
    INFO("signal " << sig);
    const pid_t pid = spawn({"fly", policy, "--episodes", "100000000", "--trace", trace.string()}, scratch.log("fly"));
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (!fs::exists(tmp) && Clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    REQUIRE(fs::exists(tmp));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // a part of the trace written
    ::kill(pid, sig);
    CHECK(wait_exit(pid) == 128 + sig);  // the signal ends it, as without lander's handler
    CHECK(!fs::exists(tmp));
    CHECK(read_bytes(trace) == "the earlier trace\n");
  }
  // replay's scratch directory and gnuplot's script, in a TMPDIR of the test's own: gone too.
  const fs::path own_tmp = scratch / "tmp";
  fs::create_directories(own_tmp);
  const char* old_tmpdir = std::getenv("TMPDIR");
  const std::string saved = old_tmpdir != nullptr ? old_tmpdir : "";
  ::setenv("TMPDIR", own_tmp.c_str(), 1);
  const pid_t pid = spawn({"replay", policy, "--out", (scratch / "descent.png").string()}, scratch.log("replay"));
  if (old_tmpdir != nullptr) {
    ::setenv("TMPDIR", saved.c_str(), 1);
  } else {
    ::unsetenv("TMPDIR");
  }
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  while (fs::is_empty(own_tmp) && Clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ::kill(pid, SIGTERM);
  const int code = wait_exit(pid);
  CHECK((code == 128 + SIGTERM || code == 0 || code == 1));  // it may have finished, or found no gnuplot
  CHECK(fs::is_empty(own_tmp));
  CHECK(!fs::exists(scratch / "descent.png.tmp"));
}

TEST_CASE("SIGKILL with two Hogwild workers: resumes complete with every episode logged once", "[crash]") {
  const Scratch scratch("hogwild");
  const fs::path dir = scratch / "run";
  constexpr std::uint64_t kEpisodes = 3000;
  const KillStats s = kill_and_resume(scratch, dir, train_args(dir, kEpisodes, 14, 100, 2), 4, 3.0, 7);
  CHECK(s.kills + s.finished_before_kill >= 1);
  const learn::CheckpointInfo info = check_checkpoint(dir);  // parses rows 1..N in order
  CHECK(info.episodes == kEpisodes);
  CHECK(info.csv_bytes == fs::file_size(dir / "episodes.csv"));
}

TEST_CASE("a file-size limit on the checkpoint: a clear error, the previous checkpoint intact and resumable",
          "[crash][full-disk]") {
  const Scratch scratch("fsize");
  const fs::path ref = scratch / "ref", dir = scratch / "run";
  REQUIRE(run(train_args(ref, 1200, 14, 300), scratch.log("ref")).code == 0);
  REQUIRE(run(train_args(dir, 600, 14, 300), scratch.log("first")).code == 0);
  const std::string before = read_bytes(dir / "checkpoint");
  REQUIRE(before.size() > 300000);  // 2^14 rows of 20 bytes: larger than the limit below, unlike the episode log
  // Resumed toward 1,200 episodes with files limited to 200,000 bytes: the next checkpoint cannot
  // be written.
  std::vector<std::string> more = resume_args(dir);
  more.insert(more.end(), {"--episodes", "1200"});
  const Result r = run(more, scratch.log("limited"), {.fsize_limit = 200000});
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("lander: error: cannot write '" + (dir / "checkpoint.tmp").string() + "': File too large") !=
        std::string::npos);
  CHECK(read_bytes(dir / "checkpoint") == before);
  CHECK(!fs::exists(dir / "checkpoint.tmp"));
  CHECK(check_checkpoint(dir).episodes == 600);
  // The limit lifted, the run resumes from that checkpoint and ends where an uninterrupted one does.
  const Result done = run(resume_args(dir), scratch.log("resumed"));
  INFO(done.err);
  REQUIRE(done.code == 0);
  CHECK(read_bytes(dir / "episodes.csv") == read_bytes(ref / "episodes.csv"));
  CHECK(read_bytes(dir / "checkpoint") == read_bytes(ref / "checkpoint"));
}

TEST_CASE("a file-size limit on the episode log: a clear error, the previous checkpoint intact and resumable",
          "[crash][full-disk]") {
  const Scratch scratch("csv");
  const fs::path ref = scratch / "ref", dir = scratch / "run";
  REQUIRE(run(train_args(ref, 600, 8, 50), scratch.log("ref")).code == 0);
  // 2^8 rows: a checkpoint of a few KiB, so the episode log reaches 30,000 bytes first.
  const Result r = run(train_args(dir, 600, 8, 50), scratch.log("limited"), {.fsize_limit = 30000});
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("lander: error: cannot write '" + (dir / "episodes.csv").string() + "': File too large") !=
        std::string::npos);
  const learn::CheckpointInfo info = check_checkpoint(dir);
  CHECK(info.episodes > 0);
  CHECK(info.episodes < 600);
  CHECK(info.episodes % 50 == 0);
  const Result done = run(resume_args(dir), scratch.log("resumed"));
  INFO(done.err);
  REQUIRE(done.code == 0);
  CHECK(read_bytes(dir / "episodes.csv") == read_bytes(ref / "episodes.csv"));
  CHECK(read_bytes(dir / "checkpoint") == read_bytes(ref / "checkpoint"));
}

TEST_CASE("a resumed run checkpoints at multiples of --checkpoint-every, not every N episodes from where it resumed",
          "[crash][full-disk]") {
  // Trained to 60 episodes (checkpoints 50 and 60), then resumed toward 130: the next checkpoint is
  // at 100. A file-size limit that the episode log reaches in row 106 shows which was written: the
  // checkpoint left is 100's, not 60's (a checkpoint at 110 would not have been written).
  const Scratch scratch("schedule");
  const fs::path ref = scratch / "ref", dir = scratch / "run";
  REQUIRE(run(train_args(ref, 130, 8, 50), scratch.log("ref")).code == 0);
  const std::string log = read_bytes(ref / "episodes.csv");
  std::size_t end_of_row_105 = 0;
  for (int line = 0; line < 106; ++line) end_of_row_105 = log.find('\n', end_of_row_105) + 1;  // the header, rows 1..105
  REQUIRE(run(train_args(dir, 60, 8, 50), scratch.log("first")).code == 0);
  REQUIRE(fs::file_size(dir / "checkpoint") < end_of_row_105);  // the limit stops the log, not the checkpoint
  std::vector<std::string> more = resume_args(dir);
  more.insert(more.end(), {"--episodes", "130"});
  const Result r = run(more, scratch.log("limited"), {.fsize_limit = end_of_row_105});
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("File too large") != std::string::npos);
  CHECK(check_checkpoint(dir).episodes == 100);
}

TEST_CASE("a full tmpfs: a clear error, the previous checkpoint intact and resumable (root only)",
          "[crash][full-disk]") {
  const Scratch scratch("tmpfs");
  const fs::path mnt = scratch / "mnt", ref = scratch / "ref", copy = scratch / "copy";
  fs::create_directories(mnt);
  // 600 KiB: room for one checkpoint of 2^14 rows (320 KiB) and the log, not for the next
  // checkpoint's temporary file beside it.
  const test::MountedTmpfs tmpfs(mnt, "600k");
  if (!tmpfs.mounted) {
    WARN("skipped: mounting a tmpfs needs root (the file-size limit tests cover the same path)");
    return;
  }
  const fs::path dir = mnt / "run";
  REQUIRE(run(train_args(ref, 1200, 14, 300), scratch.log("ref")).code == 0);
  const Result r = run(train_args(dir, 1200, 14, 300), scratch.log("tmpfs"));
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("lander: error: cannot write '" + (dir / "checkpoint.tmp").string() + "': No space left on device") !=
        std::string::npos);
  CHECK(!fs::exists(dir / "checkpoint.tmp"));
  CHECK(check_checkpoint(dir).episodes == 300);
  // Moved to a disk with room, the run resumes and ends where an uninterrupted one does.
  fs::copy(dir, copy);
  const Result done = run(resume_args(copy), scratch.log("resumed"));
  INFO(done.err);
  REQUIRE(done.code == 0);
  CHECK(read_bytes(copy / "episodes.csv") == read_bytes(ref / "episodes.csv"));
  CHECK(read_bytes(copy / "checkpoint") == read_bytes(ref / "checkpoint"));
}

namespace {

// Whether `pid` runs lander and has a handler installed for `sig` (SigCgt of /proc/PID/status).
// Before its exec the child is a copy of this test, with Catch2's handlers.
bool catches(pid_t pid, int sig) {
  const std::string proc = "/proc/" + std::to_string(pid);
  std::error_code ec;
  if (fs::read_symlink(proc + "/exe", ec) != fs::canonical(LANDER_EXE)) return false;
  std::ifstream in(proc + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("SigCgt:", 0) == 0) return (std::stoull(line.substr(7), nullptr, 16) >> (sig - 1) & 1) != 0;
  }
  return false;
}

std::string episode_field(const std::string& csv, std::size_t line, int field, std::size_t* at = nullptr) {
  std::size_t start = 0;
  for (std::size_t l = 1; l < line; ++l) start = csv.find('\n', start) + 1;
  for (int f = 0; f < field; ++f) start = csv.find(',', start) + 1;
  if (at != nullptr) *at = start;
  return csv.substr(start, csv.find_first_of(",\n", start) - start);
}

}  // namespace

TEST_CASE("file inputs: /dev/zero, sparse files, FIFOs without a writer and non-regular run files are refused at once",
          "[inputs]") {
  const Scratch scratch("inputs");
  const fs::path run_dir = scratch / "run";
  REQUIRE(run(train_args(run_dir, 50, 10, 50), scratch.log("train")).code == 0);
  const fs::path fifo = scratch / "fifo", sparse3 = scratch / "sparse3", sparse5 = scratch / "sparse5";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  for (const auto& [file, size] : {std::pair{sparse3, 3ULL << 30}, std::pair{sparse5, 5ULL << 30}}) {
    std::ofstream(file).close();
    fs::resize_file(file, size);  // holes: no disk space
  }
  const fs::path experiment = scratch / "ex.json";
  learn::write_file_atomically(experiment, R"({"name": "t", "episodes": 20, "seeds": [1], "variants": [{"name": "a"}]})");
  // Copies of the run, each with one file replaced.
  int copies = 0;
  const auto run_with = [&](const std::string& file, const std::function<void(const fs::path&)>& replace) {
    const fs::path copy = scratch / ("copy" + std::to_string(++copies));
    fs::copy(run_dir, copy);
    fs::remove(copy / file);
    replace(copy / file);
    return copy.string();
  };
  const auto to_zero = [](const fs::path& p) { fs::create_symlink("/dev/zero", p); };
  const std::string zero_config = run_with("config.json", to_zero), zero_log = run_with("episodes.csv", to_zero);
  const std::string fifo_checkpoint = run_with("checkpoint", [](const fs::path& p) { REQUIRE(::mkfifo(p.c_str(), 0600) == 0); });
  const std::string big_config = run_with("config.json", [](const fs::path& p) { learn::write_file_atomically(p, std::string(2 << 20, ' ')); });
  const fs::path sweep_dir = scratch / "sweep";
  fs::create_directories(sweep_dir);
  to_zero(sweep_dir / "experiment.json");
  const std::string out = (scratch / "out").string(), no_writer = fifo.string() + ": no process wrote to this FIFO within 2 s";
  const std::string not_blob = "lander: error: '/dev/zero' is not a valid policy: wrong magic: not a lander policy blob\n";
  struct Case {
    std::vector<std::string> args;
    int code;
    std::string out, err;  // the whole of stdout; stderr
  };
  const std::vector<Case> cases = {
      // A policy is read to one byte past the size its header declares (385 bytes when it is not a blob).
      {{"inspect", "/dev/zero"}, 1, R"({"policy":"/dev/zero","valid":false,"bytes":385,"error":"wrong magic: not a lander policy blob"})" "\n", ""},
      {{"fly", "/dev/zero"}, 1, "", not_blob},
      {{"record", "/dev/zero", "--out", out}, 1, "", not_blob},
      {{"golden", "controller", "--policy", "/dev/zero"}, 1, "", not_blob},
      {{"bench", "controller", "--policy", "/dev/zero"}, 1, "", "lander: error: --policy: '/dev/zero' is not a valid paper-configuration policy: wrong magic: not a lander policy blob\n"},
      {{"inspect", sparse3.string()}, 1,
       R"({"policy":")" + sparse3.string() + R"(","valid":false,"bytes":3221225472,"error":"wrong magic: not a lander policy blob"})" "\n", ""},
      {{"inspect", sparse5.string()}, 2, "", "lander: error: " + sparse5.string() + ": more than 4294967295 bytes, the limit for a policy blob\n"},
      {{"inspect", fifo.string()}, 2, "", "lander: error: " + no_writer + "\n"},
      {{"fly", fifo.string()}, 2, "", "lander: error: " + no_writer + "\n"},
      {{"sweep", fifo.string(), "--out", out}, 2, "", "lander: error: " + no_writer + "\n"},
      {{"sweep", "/dev/zero", "--out", out}, 2, "", "lander: error: /dev/zero: more than 1048576 bytes, the limit for an experiment file\n"},
      {{"sweep", experiment.string(), "--out", sweep_dir.string()}, 1, "",
       "lander: error: " + (sweep_dir / "experiment.json").string() + ": a sweep's experiment.json must be a regular file\n"},
      {{"train", "--out", zero_config, "--resume", "--quiet"}, 2, "",
       "lander: error: --resume: " + zero_config + "/config.json: a run's config.json must be a regular file\n"},
      {{"export", zero_config, "--out", out}, 2, "",
       "lander: error: export: " + zero_config + "/config.json: a run's config.json must be a regular file\n"},
      {{"train", "--out", big_config, "--resume", "--quiet"}, 2, "",
       "lander: error: --resume: " + big_config + "/config.json: more than 1048576 bytes, the limit for a run's config.json\n"},
      {{"train", "--out", zero_log, "--resume", "--episodes", "100", "--quiet"}, 1, "",
       "lander: error: " + zero_log + "/episodes.csv: a run's episodes.csv must be a regular file\n"},
      {{"train", "--out", fifo_checkpoint, "--resume", "--episodes", "100", "--quiet"}, 1, "",
       "lander: error: " + fifo_checkpoint + "/checkpoint: a run's checkpoint must be a regular file\n"},
      {{"export", fifo_checkpoint, "--out", out}, 1, "",
       "lander: error: " + fifo_checkpoint + "/checkpoint: a run's checkpoint must be a regular file\n"},
  };
  int n = 0;
  for (const Case& c : cases) {
    std::string line;
    for (const std::string& a : c.args) line += " " + a;
    INFO("lander" << line);
    const auto t0 = Clock::now();
    // Before the fix each of these read until std::bad_alloc (16.8 GB) or hung.
    const Result r = run(c.args, scratch.log("input" + std::to_string(++n)), {.memory_limit = 1ULL << 30}, std::chrono::seconds(30));
    CHECK(r.code == c.code);
    CHECK(r.out == c.out);
    CHECK(r.err == c.err);
    CHECK(seconds_since(t0) < 10.0);
  }
  CHECK(!fs::exists(out));
  // A FIFO whose writer comes a moment after lander opened it is still read: the open does not wait,
  // the read gives a writer 2 s to come.
  const std::string blob = read_bytes(fs::path(LANDER_GOLDEN_DIR) / "policy_h15.llpb");
  std::thread writer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    int fd = -1;
    for (int tries = 0; fd < 0 && tries < 1000; ++tries) {
      fd = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK);  // ENXIO until lander holds the read end
      if (fd < 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (fd < 0) return;
    ::fcntl(fd, F_SETFL, 0);
    for (std::size_t at = 0; at < blob.size();) {
      const ssize_t w = ::write(fd, blob.data() + at, blob.size() - at);
      if (w <= 0) break;
      at += static_cast<std::size_t>(w);
    }
    ::close(fd);
  });
  const Result late = run({"inspect", fifo.string()}, scratch.log("late"), {}, std::chrono::seconds(30));
  writer.join();
  INFO(late.err);
  CHECK(late.code == 0);
  CHECK(late.out.find(R"("valid":true,"bytes":)" + std::to_string(blob.size())) != std::string::npos);
}

TEST_CASE("a resume refuses an episode log row that does not parse, an infinite return included, and changes nothing",
          "[crash]") {
  const Scratch scratch("rows");
  const fs::path dir = scratch / "run";
  REQUIRE(run(train_args(dir, 300, 10, 100), scratch.log("train")).code == 0);
  std::map<std::string, std::string> before;
  for (const auto& e : fs::directory_iterator(dir)) before[e.path().filename().string()] = read_bytes(e.path());
  const std::string csv = before.at("episodes.csv");
  std::vector<std::string> more = resume_args(dir);
  more.insert(more.end(), {"--episodes", "400"});
  const std::string log = (dir / "episodes.csv").string();
  // Same-length edits: a return that overflows to infinity (it was resumed, and summary.json said
  // "cumulative_return":null), an unknown outcome (taken as "flying"), the header.
  std::size_t at = 0;
  const std::string ret = episode_field(csv, 201, 1, &at);
  REQUIRE(ret.size() >= 5);
  std::string infinite = csv, outcome = csv, header = csv;
  infinite.replace(at, ret.size(), "1e" + std::string(ret.size() - 2, '3'));
  const std::string o = episode_field(csv, 101, 2, &at);
  outcome.replace(at + o.size() - 1, 1, "x");
  header[3] = 'X';
  for (const auto& [text, why] : {std::pair{infinite, "row 200 (line 201): bad return"}, std::pair{outcome, "row 100 (line 101): bad outcome"},
                                  std::pair{header, "line 1 is not the episode log's header"}}) {
    learn::write_file_atomically(dir / "episodes.csv", text);
    const Result r = run(more, scratch.log("resume"));
    CHECK(r.code == 1);
    CHECK(r.err == "lander: error: " + log + ": " + why + "\n");
    for (const auto& [name, bytes] : before) CHECK(read_bytes(dir / name) == (name == "episodes.csv" ? text : bytes));
  }
  // A log shorter than its checkpoint says so, with both sizes.
  learn::write_file_atomically(dir / "episodes.csv", csv.substr(0, 1000));
  const Result r = run(more, scratch.log("short"));
  CHECK(r.code == 1);
  CHECK(r.err == "lander: error: " + log + ": 1000 bytes, fewer than the " + std::to_string(csv.size()) + " its checkpoint covers\n");
  // Restored, the run resumes.
  learn::write_file_atomically(dir / "episodes.csv", csv);
  CHECK(run(more, scratch.log("resumed")).code == 0);
  CHECK(read_bytes(dir / "summary.json").find("null") == std::string::npos);
}

TEST_CASE("a train started under nohup (SIGHUP ignored) trains on through a SIGHUP", "[crash]") {
  const Scratch scratch("nohup");
  const fs::path dir = scratch / "run";
  const pid_t pid = spawn(train_args(dir, 100000, 14, 100), scratch.log("train"), {.sighup_ignored = true});
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  while (!catches(pid, SIGTERM)) {  // the handlers are in place
    int status = 0;
    REQUIRE(::waitpid(pid, &status, WNOHANG) == 0);
    REQUIRE(Clock::now() < deadline);
  }
  CHECK_FALSE(catches(pid, SIGHUP));
  ::kill(pid, SIGHUP);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  int status = 0;
  CHECK(::waitpid(pid, &status, WNOHANG) == 0);  // still training
  ::kill(pid, SIGTERM);
  CHECK(wait_exit(pid) == 130);
}

TEST_CASE("SIGINT is never lost: a train started with SIGINT ignored catches it before it touches its run", "[crash]") {
  // A shell script's `cmd &` starts cmd with SIGINT ignored; the handler came after the run's
  // files were rewritten, so a Ctrl-C or `kill -INT` in the first 8 ms (100 ms on --resume) was dropped.
  const Scratch scratch("sigint");
  const fs::path dir = scratch / "run";
  // 2^20 rows: reading the checkpoint back takes tens of milliseconds before anything is written.
  REQUIRE(run(train_args(dir, 50, 20, 50), scratch.log("train")).code == 0);
  const auto inode = [](const fs::path& p) {
    struct stat st {};
    return ::stat(p.c_str(), &st) == 0 ? st.st_ino : 0;
  };
  const ino_t config = inode(dir / "config.json");
  REQUIRE(config != 0);
  std::vector<std::string> more = resume_args(dir);
  more.insert(more.end(), {"--episodes", "100000"});
  const pid_t pid = spawn(more, scratch.log("resume"), {.sigint_ignored = true});
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  while (!catches(pid, SIGINT)) {
    int status = 0;
    REQUIRE(::waitpid(pid, &status, WNOHANG) == 0);  // still running
    REQUIRE(Clock::now() < deadline);
  }
  // The handler is in place, and the run as it was: config.json not yet rewritten, summary.json
  // not yet removed.
  CHECK(inode(dir / "config.json") == config);
  CHECK(fs::exists(dir / "summary.json"));
  ::kill(pid, SIGINT);
  CHECK(wait_exit(pid) == 130);
  CHECK(check_checkpoint(dir).episodes < 100000);
}

TEST_CASE("a run directory holding only lander's temporary files: empty for a fresh run, no run to resume", "[crash]") {
  // What a SIGKILL in the first milliseconds of `train` leaves.
  const Scratch scratch("leftovers");
  const fs::path dir = scratch / "run";
  fs::create_directories(dir);
  learn::write_file_atomically(dir / "config.json.tmp", "{\n  \"vers");
  learn::write_file_atomically(dir / "checkpoint.tmp", "LLCK");
  const Result resume = run(resume_args(dir), scratch.log("resume"));
  CHECK(resume.code == 2);
  CHECK(resume.err == "lander: error: --resume: '" + dir.string() + "' holds no run (no config.json)\n");
  const Result fresh = run(train_args(dir, 50, 10, 50), scratch.log("fresh"));
  INFO(fresh.err);
  CHECK(fresh.code == 0);
  CHECK(!fs::exists(dir / "config.json.tmp"));
  CHECK(!fs::exists(dir / "checkpoint.tmp"));
  CHECK(check_checkpoint(dir).episodes == 50);
  // Anything else still makes the directory not empty.
  const fs::path other = scratch / "other";
  fs::create_directories(other);
  learn::write_file_atomically(other / "config.json.tmp", "{");
  learn::write_file_atomically(other / "notes.txt", "mine");
  const Result refused = run(train_args(other, 50, 10, 50), scratch.log("other"));
  CHECK(refused.code == 1);
  CHECK(refused.err.find("is not empty: use --resume") != std::string::npos);
  CHECK(fs::exists(other / "config.json.tmp"));
}
