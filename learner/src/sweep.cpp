#include "lander/learn/sweep.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fstream>
#include <map>
#include <optional>
#include <stdexcept>
#include <thread>

#include "lander/learn/build_info.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/stop_signals.hpp"

extern char** environ;

namespace lander::learn {

namespace fs = std::filesystem;

namespace {

fs::path absolute_dir(const fs::path& dir) { return fs::absolute(dir).lexically_normal(); }

std::string busy_message(const fs::path& dir) {
  return "another `lander sweep`, or a `lander train` it started, is running in '" + dir.string() + "'";
}

fs::path log_path(const fs::path& dir, const Experiment& ex, const SweepRun& r) {
  return dir / "logs" / ex.variants[r.variant].name / ("seed-" + std::to_string(r.seed) + ".log");
}

std::string describe(const Experiment& ex, const SweepRun& r) {
  return ex.variants[r.variant].name + " seed " + std::to_string(r.seed);
}

// A finished or resumable run must be the run this sweep asks for, or skipping or resuming it would
// mix runs of different configurations into one curve.
std::string mismatch(const fs::path& run_dir, const SweepRun& r) {
  TrainOptions saved;
  try {
    saved = load_run_options(run_dir);
  } catch (const std::exception& e) {
    return e.what();
  }
  if (fingerprint(saved) != fingerprint(r.options)) return "its config.json holds other options";
  if (saved.episodes != r.options.episodes) {
    return "it has " + std::to_string(saved.episodes) + " episodes, the sweep " + std::to_string(r.options.episodes);
  }
  return "";
}

// A run's log, for its last line: its own file (spawn() creates it), a few lines a minute.
constexpr InputKind kRunLogInput{"a run's log", 64 << 20, true};

std::string last_line(const fs::path& path) {
  std::string text;
  try {
    text = read_text_file(path, kRunLogInput);
  } catch (const std::exception&) {
    return "";
  }
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  const std::size_t nl = text.rfind('\n');
  std::string line = nl == std::string::npos ? text : text.substr(nl + 1);
  const std::size_t cr = line.rfind('\r');  // progress bars redraw with \r
  if (cr != std::string::npos) line = line.substr(cr + 1);
  return line.size() > 200 ? line.substr(0, 200) + "..." : line;
}

// Starts a trainer writing to `log`. It inherits `held_lock` (sweep.lock): a trainer left running
// by a sweep killed outright still holds the directory, so a new sweep is refused as busy rather
// than counting that run, which is going well, as failed.
pid_t spawn(const std::vector<std::string>& argv, const fs::path& log, int held_lock) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, held_lock, held_lock);  // the same number: clears close-on-exec
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("cannot start '" + argv[0] + "': " + std::strerror(rc));
  return pid;
}

// Slurm expands % in --output and splits #SBATCH lines at white space.
void check_slurm_path(const fs::path& p) {
  const std::string s = p.string();
  if (s.find_first_of(" \t\n%'\"\\") != std::string::npos) {
    throw std::invalid_argument("--emit slurm: the sweep directory '" + s +
                             "' holds white space, quotes, backslashes or %, which #SBATCH lines cannot carry");
  }
}

// A file of a reused run: a hard link, or a synced copy where the file system cannot link it.
void link_or_copy(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  fs::create_hard_link(from, to, ec);
  if (!ec) return;
  fs::copy_file(from, to, ec);
  if (ec) throw std::runtime_error("--reuse: cannot copy '" + from.string() + "' to '" + to.string() + "': " + ec.message());
  sync_path(to);
}

// Makes run_dir (absent or empty) a copy of the finished run `from`: built beside it under a
// hidden temporary name, which the report's and the sweep's seed-* names never match, then
// renamed into place.
void take_run(const fs::path& from, const fs::path& run_dir) {
  const fs::path tmp = run_dir.parent_path() / ("." + run_dir.filename().string() + ".reuse");
  fs::remove_all(tmp);  // left by an interrupted reuse
  try {
    fs::create_directories(tmp);
    for (const auto& entry : fs::directory_iterator(from))
      if (entry.is_regular_file()) link_or_copy(entry.path(), tmp / entry.path().filename());
    sync_path(tmp);
    if (fs::exists(run_dir)) fs::remove(run_dir);  // empty
    fs::rename(tmp, run_dir);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
  sync_path(run_dir.parent_path());
}

// reuse_finished_runs() for a caller that holds DIR's sweep.lock.
std::vector<ReusedRun> reuse_locked(const Experiment& ex, const fs::path& dir, const std::vector<fs::path>& sources,
                                    bool quiet) {
  try {
    check_reuse_sources(dir, sources);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(e.what());
  }
  // Every source's variant directories, sources in the order given, each one's variants by name.
  std::vector<fs::path> variants;
  for (const fs::path& source : sources) {
    std::vector<fs::path> own;
    for (const auto& entry : fs::directory_iterator(absolute_dir(source) / "runs"))
      if (entry.is_directory()) own.push_back(entry.path());
    std::sort(own.begin(), own.end());
    variants.insert(variants.end(), own.begin(), own.end());
  }
  std::vector<ReusedRun> reused;
  for (const SweepRun& r : sweep_runs(ex)) {
    const fs::path run_dir = dir / r.relative;
    if (fs::exists(run_dir) && !(fs::is_directory(run_dir) && fs::is_empty(run_dir))) continue;
    const std::string seed_dir = "seed-" + std::to_string(r.seed);
    const auto same = std::find_if(variants.begin(), variants.end(), [&](const fs::path& v) {
      return run_state(v / seed_dir) == RunState::finished && mismatch(v / seed_dir, r).empty();
    });
    if (same == variants.end()) continue;
    const fs::path from = *same / seed_dir;
    take_run(from, run_dir);
    reused.push_back({r.relative, from});
    std::ofstream(log_path(dir, ex, r), std::ios::app) << "lander sweep: reused " << from.string() << "\n";
    if (!quiet) std::fprintf(stderr, "lander sweep: %s: reused %s\n", r.relative.c_str(), from.c_str());
  }
  return reused;
}

// How many of the runs in run_dirs each build history other than this build alone trained
// (run_build()). A run is compared with what this build records for the run's math library.
std::map<std::string, std::size_t> other_builds(const std::vector<fs::path>& run_dirs) {
  std::map<std::string, std::size_t> builds;
  for (const fs::path& d : run_dirs) {
    const std::string b = run_build(d);
    if (b != build_description(run_math_library(d))) ++builds[b];
  }
  return builds;
}

}  // namespace

void check_reuse_sources(const fs::path& dir_in, const std::vector<fs::path>& sources) {
  const fs::path dir = absolute_dir(dir_in);
  for (const fs::path& s : sources) {
    const fs::path source = absolute_dir(s);
    if (source == dir) throw std::invalid_argument("--reuse: '" + source.string() + "' is the sweep directory itself");
    if (!fs::is_directory(source / "runs")) {
      throw std::invalid_argument("--reuse: '" + source.string() + "' is not a sweep directory (no runs/)");
    }
  }
}

std::vector<ReusedRun> reuse_finished_runs(const Experiment& ex, const fs::path& dir_in, const std::vector<fs::path>& sources,
                                           bool quiet) {
  const fs::path dir = absolute_dir(dir_in);
  const ExclusiveLock lock(dir / "sweep.lock", busy_message(dir));
  return reuse_locked(ex, dir, sources, quiet);
}

RunState run_state(const fs::path& run_dir) {
  if (fs::exists(run_dir / "summary.json")) return RunState::finished;
  if (fs::exists(run_dir / "checkpoint")) return RunState::resumable;
  return RunState::fresh;
}

void prepare_sweep(const Experiment& ex, const fs::path& dir_in, const std::string& lander) {
  const fs::path dir = absolute_dir(dir_in);
  if (fs::exists(dir) && !fs::is_directory(dir)) throw std::runtime_error("'" + printable_path(dir) + "' is not a directory");
  const fs::path saved = dir / "experiment.json";
  Experiment held = ex;  // what the directory holds once this sweep has run
  if (fs::exists(saved)) {
    Experiment existing;
    try {
      existing = parse_experiment(read_text_file(saved, kSweepExperimentInput));
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(saved.string() + ": " + e.what());
    }
    const std::string why = incompatibility(existing, ex);
    if (!why.empty()) {
      throw std::runtime_error("'" + printable_path(dir) + "' holds another sweep (" + why + "): use another --out");
    }
    try {
      held = merged_experiment(existing, ex);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(saved.string() + ": " + e.what());
    }
  } else if (fs::exists(dir) && !fs::is_empty(dir)) {
    throw std::runtime_error("'" + printable_path(dir) + "' is not empty and holds no sweep (no experiment.json)");
  }
  // A local sweep running here holds sweep.lock (run_sweep): refuse before rewriting the resolved
  // experiment and the commands it is running (held while they are written).
  std::optional<ExclusiveLock> busy;
  if (fs::exists(dir / "sweep.lock")) busy.emplace(dir / "sweep.lock", busy_message(dir));
  fs::create_directories(dir / "runs");
  for (const ExperimentVariant& v : ex.variants) fs::create_directories(dir / "logs" / v.name);
  write_file_atomically(saved, experiment_json(held));
  const std::vector<SweepRun> runs = sweep_runs(held);
  std::string commands = "# lander sweep " + ex.name + ": the `lander train` command of each of its " +
                         std::to_string(runs.size()) +
                         " runs.\n# A run whose directory holds summary.json is finished and skipped; one with a "
                         "checkpoint\n# is continued with --resume appended; any other is started (again) with "
                         "--force appended.\n";
  for (const SweepRun& r : runs) commands += shell_command(train_command(lander, r.options, dir / r.relative)) + "\n";
  write_file_atomically(dir / "commands.txt", commands);
}

std::string SweepResult::json() const {
  JsonLine j;
  j.add("runs", static_cast<std::uint64_t>(runs))
      .add("skipped", static_cast<std::uint64_t>(skipped))
      .add("reused", static_cast<std::uint64_t>(reused))
      .add("other_build", static_cast<std::uint64_t>(other_build))
      .add("resumed", static_cast<std::uint64_t>(resumed))
      .add("started", static_cast<std::uint64_t>(started))
      .add("failed", static_cast<std::uint64_t>(failed))
      .add("interrupted", interrupted)
      .add("seconds", seconds);
  return j.str();
}

SweepResult run_sweep(const Experiment& ex, const fs::path& dir_in, const SweepOptions& opt) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const fs::path dir = absolute_dir(dir_in);
  // Two sweeps in one directory would run the same runs twice at once.
  const ExclusiveLock lock(dir / "sweep.lock", busy_message(dir));
  const std::vector<SweepRun> runs = sweep_runs(ex);
  SweepResult result;
  result.runs = runs.size();
  result.reused = reuse_locked(ex, dir, opt.reuse, opt.quiet).size();
  struct Pending {
    const SweepRun* run;
    RunState state;
  };
  std::deque<Pending> todo;
  std::vector<fs::path> trained;  // finished (skipped or reused) or resumable
  for (const SweepRun& r : runs) {
    const fs::path run_dir = dir / r.relative;
    const RunState s = run_state(run_dir);
    if (s != RunState::fresh) {
      const std::string why = mismatch(run_dir, r);
      if (!why.empty()) {
        throw std::runtime_error("run '" + run_dir.string() + "' is not the run this sweep asks for (" + why +
                                 "): remove it or use another --out");
      }
    }
    if (s != RunState::fresh) trained.push_back(run_dir);
    if (s == RunState::finished) {
      ++result.skipped;
    } else {
      todo.push_back({&r, s});
    }
  }
  result.skipped -= result.reused;  // every reused run is finished now; skipped counts the others
  const std::map<std::string, std::size_t> builds = other_builds(trained);
  for (const auto& [build, count] : builds) result.other_build += count;
  const std::size_t to_run = todo.size();
  if (!opt.quiet) {
    const std::string reused = result.reused > 0 ? ", " + std::to_string(result.reused) + " reused" : "";
    std::fprintf(stderr, "lander sweep: %zu runs in %s: %zu finished%s, %zu to run, %d at a time\n", runs.size(),
                 dir.c_str(), result.skipped, reused.c_str(), to_run, opt.jobs);
    if (!builds.empty()) {
      std::string list;
      for (const auto& [build, count] : builds) list += "\n  " + std::to_string(count) + " by " + build;
      const bool one = result.other_build == 1;
      std::fprintf(stderr, "lander sweep: %zu %s here %s trained, in whole or in part, by another build than this one (%s):%s\n",
                   result.other_build, one ? "run" : "runs", one ? "was" : "were", build_description().c_str(), list.c_str());
    }
  }

  struct Running {
    const SweepRun* run;
    Clock::time_point start;
  };
  std::map<pid_t, Running> running;
  const StopSignals signals;
  bool forwarded = false;
  std::size_t done = 0;
  while (!todo.empty() || !running.empty()) {
    if (signals.requested() && !forwarded) {
      // The runs stop at their next checkpoint-safe point and keep what they have (--resume).
      for (const auto& [pid, r] : running) ::kill(pid, SIGTERM);
      forwarded = true;
      result.interrupted = true;
    }
    while (!signals.requested() && !todo.empty() && running.size() < static_cast<std::size_t>(opt.jobs)) {
      const Pending p = todo.front();
      todo.pop_front();
      std::vector<std::string> argv = train_command(opt.lander, p.run->options, dir / p.run->relative);
      argv.emplace_back(p.state == RunState::resumable ? "--resume" : "--force");
      const pid_t pid = spawn(argv, log_path(dir, ex, *p.run), lock.fd());
      running[pid] = {p.run, Clock::now()};
      ++(p.state == RunState::resumable ? result.resumed : result.started);
    }
    if (signals.requested() && !todo.empty()) todo.clear();
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, WNOHANG);
    if (pid <= 0) {
      // Polling keeps signal handling simple (no race between a flag check and a blocking wait).
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      continue;
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;  // not one of ours
    const SweepRun& r = *it->second.run;
    const double secs = std::chrono::duration<double>(Clock::now() - it->second.start).count();
    running.erase(it);
    ++done;
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    const bool stopped = result.interrupted && WIFEXITED(status) && WEXITSTATUS(status) == 130;
    std::string why;
    if (ok) why = mismatch(dir / r.relative, r);  // the command made exactly the declared run
    if (!ok && !stopped) ++result.failed;
    if (ok && !why.empty()) ++result.failed;
    if (opt.quiet) continue;
    const fs::path log = log_path(dir, ex, r);
    if (ok && why.empty()) {
      std::fprintf(stderr, "lander sweep: [%zu/%zu] %s: done in %.1f s\n", done, to_run, describe(ex, r).c_str(), secs);
    } else if (ok) {
      std::fprintf(stderr, "lander sweep: [%zu/%zu] %s: FAILED: %s\n", done, to_run, describe(ex, r).c_str(), why.c_str());
    } else if (stopped) {
      std::fprintf(stderr, "lander sweep: %s: stopped at a checkpoint\n", describe(ex, r).c_str());
    } else {
      const std::string code = WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                                 : "signal " + std::to_string(WTERMSIG(status));
      const std::string last = last_line(log);
      std::fprintf(stderr, "lander sweep: [%zu/%zu] %s: FAILED (%s): %s (log: %s)\n", done, to_run,
                   describe(ex, r).c_str(), code.c_str(), last.empty() ? "its log is empty" : last.c_str(), log.c_str());
    }
  }
  result.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return result;
}

std::string slurm_script(const Experiment& ex, const fs::path& dir_in, const std::string& lander, int max_parallel) {
  const fs::path dir = absolute_dir(dir_in);
  check_slurm_path(dir);
  const std::vector<SweepRun> runs = sweep_runs(ex);
  // Memory of one run: its table, as much again for headroom (the run-count arrays of Hogwild
  // workers past the second, checkpoint buffers), and the rest of the process.
  std::uint64_t mem_mb = 0;
  for (const SweepRun& r : runs) {
    const std::uint64_t table = (std::uint64_t{1} << r.options.coder.hash_bits) * sizeof(ParamRow);
    mem_mb = std::max(mem_mb, 2 * table / (1 << 20) + 256);
  }
  std::string s = "#!/bin/sh\n";
  s += "# lander sweep " + ex.name + " as a Slurm job array: one array task per run (" + std::to_string(runs.size()) +
       " runs).\n";
  s += "# Submit: sbatch " + (dir / "sweep.sbatch").string() + "   (add --wait to block until all finish)\n";
  s += "# Every task runs the same command as `lander sweep` does locally (commands.txt); a finished run\n"
       "# (summary.json) is skipped, one with a checkpoint continues with --resume, any other starts with\n"
       "# --force, so submitting again only redoes what is missing. The directory and the executable must\n"
       "# be visible under the same paths on every node.\n";
  s += "#SBATCH --job-name=lander-" + ex.name + "\n";
  s += "#SBATCH --array=0-" + std::to_string(runs.size() - 1) +
       (max_parallel > 0 ? "%" + std::to_string(max_parallel) : std::string()) + "\n";
  s += "#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n";
  s += "#SBATCH --mem=" + std::to_string(mem_mb) + "M\n";
  s += "#SBATCH --output=" + (dir / "logs" / "slurm-%A_%a.out").string() + "\n";
  s += "set -eu\n";
  s += "case \"${SLURM_ARRAY_TASK_ID:?not running as a Slurm array task}\" in\n";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const SweepRun& r = runs[i];
    s += std::to_string(i) + ") d=" + shell_quote((dir / r.relative).string()) +
         "; l=" + shell_quote(log_path(dir, ex, r).string()) + "\n  set -- " +
         shell_command(train_command(lander, r.options, dir / r.relative)) + " ;;\n";
  }
  s += "*) echo \"lander sweep: no run $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;\nesac\n";
  s += "if test -f \"$d/summary.json\"; then echo \"finished already: $d\"; exit 0; fi\n";
  s += "if test -f \"$d/checkpoint\"; then m=--resume; else m=--force; fi\n";
  s += "mkdir -p \"$(dirname \"$l\")\"\n";
  s += "echo \"$d: $*\" \"$m\"\n";
  s += "\"$@\" \"$m\" >>\"$l\" 2>&1\n";
  return s;
}

std::string parallel_jobs(const Experiment& ex, const fs::path& dir_in, const std::string& lander) {
  const fs::path dir = absolute_dir(dir_in);
  std::string s;
  for (const SweepRun& r : sweep_runs(ex)) {
    s += "d=" + shell_quote((dir / r.relative).string()) +
         "; test -f \"$d/summary.json\" || { if test -f \"$d/checkpoint\"; then m=--resume; else m=--force; fi; " +
         shell_command(train_command(lander, r.options, dir / r.relative)) + " \"$m\" >>" +
         shell_quote(log_path(dir, ex, r).string()) + " 2>&1; }\n";
  }
  return s;
}

}  // namespace lander::learn
