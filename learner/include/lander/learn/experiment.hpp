// Experiments (SPEC 5): variants x seeds of independent `lander train` runs, described by a JSON file
// (learner/experiments/*.json, format in docs/reproducing-the-paper.md), and the sweep directory that
// holds them:
//   DIR/experiment.json            the resolved experiment (every option and seed spelled out)
//   DIR/runs/<variant>/seed-<S>/   one `lander train` run directory each
//   DIR/commands.txt               the exact `lander train` command of every run
//   DIR/logs/<variant>/seed-<S>.log  what each run printed
//   DIR/sweep.sbatch, DIR/jobs.txt the same runs for Slurm / GNU parallel (--emit)
// Every engine runs the same command line per run, so the results are identical whichever ran them.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "lander/learn/trainer.hpp"

namespace lander::learn {

// Bounds that keep a hostile file from costing unbounded time or memory.
inline constexpr std::size_t kMaxExperimentBytes = 1 << 20;
// An experiment file as input: one given on the command line may be a pipe; a sweep directory's
// experiment.json is the sweep's own, a regular file.
inline constexpr InputKind kExperimentInput{"an experiment file", kMaxExperimentBytes};
inline constexpr InputKind kSweepExperimentInput{"a sweep's experiment.json", kMaxExperimentBytes, true};
inline constexpr std::size_t kMaxVariants = 64;
inline constexpr std::size_t kMaxSeeds = 10000;  // per variant
inline constexpr std::uint64_t kDefaultEpisodes = 20000;

// An experiment's or a variant's name: [A-Za-z0-9][A-Za-z0-9._-]*, at most 64 bytes (a directory
// name, and a field of the report's CSV files).
bool valid_experiment_name(std::string_view name);

struct ExperimentVariant {
  std::string name;   // directory name under runs/: [A-Za-z0-9][A-Za-z0-9._-]*, at most 64 bytes
  std::string label;  // legend text of the figures (the name if the file gives none)
  // Everything `lander train` is given, except the seed (one per run). episodes = the experiment's,
  // workers = 1 (one worker is bit-reproducible).
  TrainOptions options;
  std::vector<std::uint64_t> seeds;  // in the file's order, no duplicates
};

struct Experiment {
  std::string name;  // same rules as a variant name
  std::string title;
  std::string description;
  std::uint64_t episodes = kDefaultEpisodes;
  std::vector<ExperimentVariant> variants;
};

// Parses and validates an experiment file. Throws std::invalid_argument with one line naming the
// problem for any malformed or invalid input (bad JSON, unknown or duplicate key, wrong type, bad
// option value, duplicate variant name, empty seed list, ...). Never crashes or hangs on any bytes.
Experiment parse_experiment(std::string_view json_text);
// The resolved experiment as JSON; parse_experiment() reads it back to an equal experiment.
std::string experiment_json(const Experiment& experiment);

// "1-30", "1,2,7", "1-10,20-25": seeds (decimal, unsigned 64-bit), at most kMaxSeeds, no duplicates.
// Throws std::invalid_argument.
std::vector<std::uint64_t> parse_seed_list(std::string_view text);
// The --episodes and --seeds overrides of `lander sweep` (every variant). Throw std::invalid_argument.
void override_episodes(Experiment& experiment, std::uint64_t episodes);
void override_seeds(Experiment& experiment, const std::vector<std::uint64_t>& seeds);
// Every variant's runs with this math library (`lander sweep --math`).
void override_math(Experiment& experiment, sim::MathLibrary math);

// Empty if both are the same experiment (the same name) and every run that both share a variant
// name for would be the same run (same episodes, same learning options); otherwise a sentence saying
// what differs. Seeds, labels, titles and added or removed variants do not matter: the finished runs
// of the other stay valid.
std::string incompatibility(const Experiment& existing, const Experiment& wanted);
// What a sweep directory holds after `wanted` ran in it on top of the compatible `existing`: wanted,
// with each variant's seeds those of both (existing's first, then wanted's new ones) and existing's
// variants that wanted lacks kept after wanted's, so that experiment.json and commands.txt describe
// every run of the directory, not only the last sweep's. Throws std::invalid_argument when a
// variant would exceed kMaxSeeds.
Experiment merged_experiment(const Experiment& existing, const Experiment& wanted);

struct SweepRun {
  std::size_t variant;             // index into Experiment::variants
  std::uint64_t seed;
  std::filesystem::path relative;  // runs/<variant>/seed-<S>
  TrainOptions options;            // with the seed set
};
// Seed-major order (first seed of every variant, then the second, ...), so that a partly finished
// sweep has comparable numbers of runs per variant.
std::vector<SweepRun> sweep_runs(const Experiment& experiment);

// The `lander train` command of one run, without the mode flag: the runner adds --resume when the run
// has a checkpoint and --force when it has neither checkpoint nor summary (a finished run is skipped).
// Every option `lander train` has is spelled out (no reliance on a version's defaults); each number is
// written so that `lander train` parses back exactly this value. gamma and critic_v0 have no flag,
// and no experiment file sets them: they stay at SPEC 4's 1 and 1.
std::vector<std::string> train_command(const std::string& lander, const TrainOptions& options,
                                       const std::filesystem::path& out);
// POSIX shell quoting (single quotes) of one word and of a whole command.
std::string shell_quote(std::string_view word);
std::string shell_command(const std::vector<std::string>& argv);

}  // namespace lander::learn
