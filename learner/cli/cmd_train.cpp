// `lander train`: actor-critic training into a run directory (see docs/training.md).
#include <cstdio>

#include "cli.hpp"
#include "lander/learn/trainer.hpp"

namespace lander::cli {

namespace {

struct TrainArgs {
  learn::TrainOptions options;
  bool no_truncation = false;
  std::string variant = "original";
  std::string math = "libm";
  std::string out;
  bool resume = false, force = false, quiet = false;
};

// On --resume the run keeps its own options: any given again must agree with config.json.
void merge_resumed(CLI::App& cmd, TrainArgs& a, const learn::TrainOptions& saved) {
  learn::TrainOptions merged = saved;
  auto check = [&](const char* flag, bool same, auto given, auto kept) {
    if (cmd.count(flag) == 0 || same) return;
    std::ostringstream m;
    m << flag << " " << given << " differs from the run's " << kept << " (config.json): a resumed run keeps its options";
    throw UsageError(m.str());
  };
  const learn::TrainOptions& o = a.options;
  check("--seed", o.seed == saved.seed, o.seed, saved.seed);
  check("--workers", o.workers == saved.workers, o.workers, saved.workers);
  check("--lambda", o.coder.lambda == saved.coder.lambda, o.coder.lambda, saved.coder.lambda);
  check("--alpha-v", o.agent.alpha_v == saved.agent.alpha_v, o.agent.alpha_v, saved.agent.alpha_v);
  check("--alpha-u", o.agent.alpha_u == saved.agent.alpha_u, o.agent.alpha_u, saved.agent.alpha_u);
  check("--subsets", learn::parse_subsets(o.coder.subsets) == learn::parse_subsets(saved.coder.subsets), o.coder.subsets,
        saved.coder.subsets);
  check("--exponent", o.coder.exponent == saved.coder.exponent, o.coder.exponent, saved.coder.exponent);
  check("--hash-bits", o.coder.hash_bits == saved.coder.hash_bits, o.coder.hash_bits, saved.coder.hash_bits);
  check("--threshold", o.coder.threshold == saved.coder.threshold, o.coder.threshold, saved.coder.threshold);
  check("--variant", a.variant == sim::to_string(saved.variant), a.variant, sim::to_string(saved.variant));
  check("--math", a.math == sim::to_string(saved.math), a.math, sim::to_string(saved.math));
  check("--no-truncation", a.no_truncation == !saved.agent.truncated, "given", "truncated normal");
  if (cmd.count("--episodes")) merged.episodes = o.episodes;  // a resumed run may aim further
  if (cmd.count("--checkpoint-every")) merged.checkpoint_every = o.checkpoint_every;
  a.options = merged;
}

}  // namespace

void register_train(CLI::App& app) {
  auto a = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand("train", "Train the actor-critic agent into a run directory");
  learn::TrainOptions& o = a->options;
  cmd->add_option("--out", a->out, "Run directory (episodes.csv, config.json, checkpoint, summary.json)")
      ->required()->check(given_value());
  // The ranges of learn::validate, so that a malformed number is told the range it needs.
  add_integer_option(*cmd, "--episodes", o.episodes, "Episodes to train", 1, learn::kMaxEpisodes)->capture_default_str();
  add_integer_option(*cmd, "--seed", o.seed, "Random seed")->capture_default_str();
  add_integer_option(*cmd, "--workers", o.workers, "Parallel workers sharing the table (1 is bit-reproducible)", 1,
                     learn::kMaxWorkers)->capture_default_str();
  cmd->add_option("--alpha-v", o.agent.alpha_v, "Critic step size (> 0)")->check(finite_number())->capture_default_str();
  cmd->add_option("--alpha-u", o.agent.alpha_u, "Actor step size (> 0)")->check(finite_number())->capture_default_str();
  cmd->add_flag("--no-truncation", a->no_truncation, "Plain normal policy; the simulator clips actions");
  add_coder_options(*cmd, o.coder, learn::kMaxTrainHashBits);
  add_variant_option(*cmd, a->variant);
  add_math_option(*cmd, &a->math);
  add_integer_option(*cmd, "--checkpoint-every", o.checkpoint_every, "Episodes between checkpoints", 1)->capture_default_str();
  cmd->add_flag("--resume", a->resume, "Continue the run in --out from its checkpoint");
  cmd->add_flag("--force", a->force, "Overwrite an existing run in --out");
  cmd->add_flag("--quiet", a->quiet, "No progress bar");
  cmd->callback([a, cmd] {
    if (a->resume && a->force) throw UsageError("--resume and --force exclude each other");
    a->options.agent.truncated = !a->no_truncation;
    a->options.variant = parse_variant_option(a->variant);
    a->options.math = *sim::parse_math_library(a->math);
    if (a->resume) {
      learn::TrainOptions saved;
      try {
        saved = learn::load_run_options(a->out);
      } catch (const std::exception& e) {
        throw UsageError(std::string("--resume: ") + e.what());
      }
      merge_resumed(*cmd, *a, saved);
    }
    try {
      learn::validate(a->options);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    const auto mode = a->resume ? learn::RunMode::resume : a->force ? learn::RunMode::force : learn::RunMode::fresh;
    const learn::RunResult r = learn::train_to_directory(a->options, a->out, mode, a->quiet);
    if (r.interrupted) {
      std::fprintf(stderr, "lander: interrupted after %llu episodes; checkpoint saved: continue with --resume\n",
                   static_cast<unsigned long long>(r.summary.episodes));
      std::printf("%s\n", r.summary.json().c_str());
      std::exit(130);
    }
    std::printf("%s\n", r.summary.json().c_str());
  });
}

}  // namespace lander::cli
