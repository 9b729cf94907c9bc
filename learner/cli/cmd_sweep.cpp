// `lander sweep` (every run of an experiment, locally or emitted for Slurm / GNU parallel) and
// `lander report` (curves, figures and tests of a sweep); see docs/reproducing-the-paper.md.
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "cli.hpp"
#include "lander/learn/experiment.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/json_line.hpp"
#include "lander/learn/report.hpp"
#include "lander/learn/sweep.hpp"

namespace lander::cli {

namespace fs = std::filesystem;

namespace {

struct SweepArgs {
  std::string experiment, out, emit, seeds, lander, math;
  std::vector<std::string> reuse;
  std::uint64_t episodes = 0;
  int jobs = 1;
  bool quiet = false;
};

// The executable every run uses: the one running now, so that all runs of a sweep share one build.
std::string this_executable() {
  std::error_code ec;
  std::string exe = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec || exe.empty()) throw std::runtime_error("cannot find the running executable (/proc/self/exe): give --lander");
  const std::string deleted = " (deleted)";
  if (exe.size() > deleted.size() && exe.compare(exe.size() - deleted.size(), deleted.size(), deleted) == 0) {
    throw std::runtime_error("the running lander executable was replaced on disk; run the new one");
  }
  return exe;
}

learn::Experiment load_experiment(const SweepArgs& a, const CLI::App& cmd) {
  std::string text;
  try {
    text = learn::read_text_file(a.experiment, learn::kExperimentInput);
  } catch (const std::exception& e) {
    throw UsageError(e.what());
  }
  learn::Experiment ex;
  try {
    ex = learn::parse_experiment(text);
  } catch (const std::invalid_argument& e) {
    throw UsageError(a.experiment + ": " + e.what());
  }
  // The overrides' errors are the options' ("--seeds: ..."), not the file's.
  std::vector<std::uint64_t> seeds;
  try {
    if (cmd.count("--seeds")) seeds = learn::parse_seed_list(a.seeds);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--seeds: ") + e.what());
  }
  try {
    if (cmd.count("--episodes")) learn::override_episodes(ex, a.episodes);
    if (cmd.count("--seeds")) learn::override_seeds(ex, seeds);
    if (cmd.count("--math")) learn::override_math(ex, *sim::parse_math_library(a.math));
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return ex;
}

}  // namespace

void register_sweep(CLI::App& app) {
  auto a = std::make_shared<SweepArgs>();
  CLI::App* cmd = app.add_subcommand("sweep", "Run every (variant, seed) of an experiment file, resumably");
  cmd->add_option("experiment", a->experiment, "Experiment file (JSON), e.g. learner/experiments/fig2-truncation.json")
      ->required()->check(given_value());
  cmd->add_option("--out", a->out, "Sweep directory (experiment.json, runs/<variant>/seed-<S>/, commands.txt)")
      ->required()->check(given_value());
  add_integer_option(*cmd, "--jobs", a->jobs, "Runs at a time (local); with --emit slurm: array tasks at a time; with --emit parallel: the -j of the printed command", 1, 1024)
      ->capture_default_str();
  add_integer_option(*cmd, "--episodes", a->episodes, "Episodes per run (overrides the file)", 1, learn::kMaxEpisodes);
  cmd->add_option("--seeds", a->seeds, "Seeds of every variant, e.g. 1-10 or 1,2,5 (overrides the file)")->check(given_value());
  cmd->add_option("--math", a->math, "Every run's elementary functions: libm or portable (overrides the file; see train --math)")
      ->check(CLI::IsMember({"libm", "portable"}));
  cmd->add_option("--emit", a->emit, "Write the sweep for another engine instead of running it")
      ->check(CLI::IsMember({"slurm", "parallel"}));
  cmd->add_option("--lander", a->lander, "Executable the runs use (default: this one)")->check(given_value());
  cmd->add_option("--reuse", a->reuse,
                  "Another sweep directory whose finished runs of the same options and seed stand in for runs not yet made "
                  "(hard-linked); repeatable")
      ->allow_extra_args(false)  // one directory per --reuse: `--reuse A EXPERIMENT` leaves EXPERIMENT
      ->check(given_value());
  cmd->add_flag("--quiet", a->quiet, "No progress lines");
  cmd->callback([a, cmd] {
    const learn::Experiment ex = load_experiment(*a, *cmd);
    const std::string lander = a->lander.empty() ? this_executable() : fs::absolute(a->lander).lexically_normal().string();
    if (!a->lander.empty() && a->emit.empty() && ::access(lander.c_str(), X_OK) != 0) {
      throw UsageError("--lander: '" + lander + "' is not an executable");
    }
    const fs::path dir = fs::absolute(a->out).lexically_normal();
    // The engine's file first: a directory it cannot name is refused before the sweep creates it.
    std::string emitted;
    try {
      if (a->emit == "slurm") emitted = learn::slurm_script(ex, dir, lander, cmd->count("--jobs") ? a->jobs : 0);
      if (a->emit == "parallel") emitted = learn::parallel_jobs(ex, dir, lander);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    const std::vector<fs::path> reuse(a->reuse.begin(), a->reuse.end());
    try {
      learn::check_reuse_sources(dir, reuse);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    learn::prepare_sweep(ex, dir, lander);
    const std::size_t runs = learn::sweep_runs(ex).size();
    std::size_t reused = 0;
    if (!a->emit.empty() && !reuse.empty()) {  // a local sweep reuses under its own lock (run_sweep)
      reused = learn::reuse_finished_runs(ex, dir, reuse, a->quiet).size();
    }
    if (a->emit == "slurm") {
      const fs::path script = dir / "sweep.sbatch";
      learn::write_file_atomically(script, emitted);
      ::chmod(script.c_str(), 0755);
      learn::JsonLine j;
      j.add("emitted", "slurm").add("file", script.string()).add("runs", static_cast<std::uint64_t>(runs));
      j.add("reused", static_cast<std::uint64_t>(reused));
      j.add("submit", "sbatch " + learn::shell_quote(script.string()));
      std::printf("%s\n", j.str().c_str());
      return;
    }
    if (a->emit == "parallel") {
      const fs::path jobs = dir / "jobs.txt";
      learn::write_file_atomically(jobs, emitted);
      learn::JsonLine j;
      j.add("emitted", "parallel").add("file", jobs.string()).add("runs", static_cast<std::uint64_t>(runs));
      j.add("reused", static_cast<std::uint64_t>(reused));
      j.add("run", "parallel --will-cite -j " + std::to_string(a->jobs) + " < " + learn::shell_quote(jobs.string()));
      std::printf("%s\n", j.str().c_str());
      return;
    }
    learn::SweepOptions o;
    o.lander = lander;
    o.jobs = a->jobs;
    o.quiet = a->quiet;
    o.reuse = reuse;
    const learn::SweepResult r = learn::run_sweep(ex, dir, o);
    std::printf("%s\n", r.json().c_str());
    std::fflush(stdout);
    if (r.interrupted) std::exit(130);
    if (r.failed > 0) {
      std::fprintf(stderr, "lander: error: %zu of %zu runs failed (logs under %s/logs)\n", r.failed, r.runs, dir.c_str());
      std::exit(1);
    }
  });
}

void register_report(CLI::App& app) {
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto opt = std::make_shared<learn::ReportOptions>();
  auto no_figures = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("report", "Curves, figures and Welch tests of a sweep directory, or of run directories");
  cmd->add_option("dir", *dirs,
                  "A sweep directory (reads runs/*/seed-*/episodes.csv), or one or more run directories of "
                  "`lander train --out` (each its own curve; one still training is read as far as it got)")
      ->required()->check(given_value());
  cmd->add_option("--out", *out, "Report directory (default: DIR/report; needed with several run directories)")
      ->check(given_value());
  add_integer_option(*cmd, "--window", opt->window, "Episodes of the rolling landing-rate and return curves", 1, 1'000'000)
      ->capture_default_str();
  add_integer_option(*cmd, "--late", opt->late, "Episodes at the end whose mean return and landing rate are compared", 1, learn::kMaxEpisodes)
      ->capture_default_str();
  cmd->add_flag("--no-figures", *no_figures, "Only the tables (no gnuplot)");
  cmd->callback([dirs, out, opt, no_figures] {
    opt->figures = !*no_figures;
    for (const std::string& d : *dirs) {
      if (!fs::is_directory(d)) throw UsageError("'" + learn::printable_path(d) + "' is not a directory");
    }
    const bool runs = std::all_of(dirs->begin(), dirs->end(), [](const std::string& d) {
      return !fs::exists(fs::path(d) / "runs") && learn::is_run_directory(d);
    });
    if (dirs->size() > 1 && !runs) {
      throw UsageError("report takes one sweep directory, or one or more run directories (each with episodes.csv)");
    }
    if (dirs->size() > 1 && out->empty()) throw UsageError("--out: needed with several run directories");
    const fs::path report_dir = out->empty() ? fs::path(dirs->front()) / "report" : fs::path(*out);
    learn::Report r;
    try {
      if (runs) {
        r = learn::build_run_report(std::vector<fs::path>(dirs->begin(), dirs->end()), *opt);
      } else {
        r = learn::build_report(dirs->front(), *opt);
      }
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    for (const std::string& w : r.warnings) std::fprintf(stderr, "lander report: warning: %s\n", w.c_str());
    const std::vector<fs::path> removed = learn::write_report(r, report_dir, *opt);
    if (!removed.empty()) {
      std::string names;
      for (const fs::path& f : removed) names += (names.empty() ? "" : ", ") + learn::printable(f.filename().string());
      std::fprintf(stderr, "lander report: removed the earlier report's figures, which --no-figures does not draw again: %s\n",
                   names.c_str());
    }
    std::printf("%s\n", learn::report_summary_json(r, report_dir).c_str());
  });
}

}  // namespace lander::cli
