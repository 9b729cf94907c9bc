// `lander sweep`: every (variant, seed) run of an experiment as an independent `lander train` run in
// its own directory, locally (K subprocesses at a time) or emitted for Slurm or GNU parallel. All
// three run the same command line per run (train_command()); a finished run (summary.json) is
// skipped, one with a checkpoint is continued with --resume, any other is started with --force.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "lander/learn/experiment.hpp"

namespace lander::learn {

enum class RunState { finished, resumable, fresh };
RunState run_state(const std::filesystem::path& run_dir);

// Makes DIR a sweep of `experiment`: DIR/experiment.json, DIR/commands.txt, DIR/runs/, DIR/logs/.
// DIR may already hold a compatible sweep (see incompatibility(): e.g. the same experiment with more
// seeds); anything else throws std::runtime_error. The two files then describe every run of DIR,
// earlier sweeps' seeds included (merged_experiment()). `lander` is the executable every command runs.
void prepare_sweep(const Experiment& experiment, const std::filesystem::path& dir, const std::string& lander);

struct SweepOptions {
  std::string lander;  // executable of every run (absolute)
  int jobs = 1;        // runs at a time
  bool quiet = false;  // no progress lines on stderr
  // Sweep directories whose finished runs stand in for runs not yet made (reuse_finished_runs()).
  std::vector<std::filesystem::path> reuse;
};

struct SweepResult {
  std::size_t runs = 0;
  std::size_t skipped = 0;  // finished before this sweep started
  std::size_t reused = 0;   // taken from SweepOptions::reuse instead of being trained
  // Of the skipped, reused and resumed runs, those another build (or an unrecorded one) trained, in
  // whole or in part: their curves need not be what this build would train (run_build()).
  std::size_t other_build = 0;
  std::size_t resumed = 0;
  std::size_t started = 0;
  std::size_t failed = 0;
  bool interrupted = false;  // SIGINT/SIGTERM: running runs were stopped at a checkpoint
  double seconds = 0.0;
  std::string json() const;
};

// A run of DIR taken from another sweep directory: its directory relative to DIR, and the finished
// run it is.
struct ReusedRun {
  std::filesystem::path relative;
  std::filesystem::path from;
};
// `lander sweep --reuse`: each run of `experiment` that DIR does not hold yet (no directory, or an
// empty one) and that a finished run of one of the sweep directories `sources` already is, is made
// from it. "Is" means what a sweep checks before it skips a finished run: the same options, seed
// and episode count; the variant's name and the build may differ. The run's files are hard-linked
// into DIR (copied and synced where the file system cannot link them) under a temporary name that
// is then renamed into place, so that a run is there whole or not at all. Sources are searched in
// the order given, their variants by name. Each run taken is said on stderr ("lander sweep:
// runs/V/seed-S: reused FROM") unless `quiet`, and in the run's log. Holds DIR's sweep.lock
// meanwhile. Throws std::runtime_error, before anything is linked, for a source that is DIR or not
// a sweep directory (no runs/), and for a file that can be neither linked nor copied.
std::vector<ReusedRun> reuse_finished_runs(const Experiment& experiment, const std::filesystem::path& dir,
                                           const std::vector<std::filesystem::path>& sources, bool quiet);
// The refusals of reuse_finished_runs() about its sources, as std::invalid_argument, for checking
// a command line before anything is created.
void check_reuse_sources(const std::filesystem::path& dir, const std::vector<std::filesystem::path>& sources);

// Runs every unfinished run locally, options.jobs at a time, after prepare_sweep() (and first takes
// what it can from options.reuse, as reuse_finished_runs() does). Throws
// std::runtime_error if DIR is locked by another sweep or if a finished run is not the run asked for.
SweepResult run_sweep(const Experiment& experiment, const std::filesystem::path& dir, const SweepOptions& options);

// The same runs for other engines (after prepare_sweep()); they run nothing themselves.
// An sbatch job array, one task per run; max_parallel > 0 throttles it (--array=0-N%K). Throws
// std::invalid_argument for a directory whose path #SBATCH lines cannot carry (white space, quotes,
// backslashes, %).
std::string slurm_script(const Experiment& experiment, const std::filesystem::path& dir, const std::string& lander,
                         int max_parallel);
// One POSIX shell command per line, for `parallel --will-cite -j K < jobs.txt` (add --sshlogin to
// spread them over hosts that share DIR and the executable's path).
std::string parallel_jobs(const Experiment& experiment, const std::filesystem::path& dir, const std::string& lander);

}  // namespace lander::learn
