// `lander baseline`: the classical feedback controller (host_sim/baseline.hpp) flown over the standard
// initial states; prints one JSON line with the flight summary.
#include <cstdio>
#include <memory>

#include "cli.hpp"
#include "lander/learn/flight.hpp"
#include "lander/sim/baseline.hpp"

namespace lander::cli {

void register_baseline(CLI::App& app) {
  struct Args {
    int episodes = 200;
    std::uint64_t seed = 1;
    std::string variant = "original";
    std::string trace;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "baseline", "Fly the classical feedback controller over N episodes (episode i seeded derive_seed(S, i))");
  add_integer_option(*cmd, "--episodes", args->episodes, "Number of episodes", 1, 100'000'000)->capture_default_str();
  add_integer_option(*cmd, "--seed", args->seed, "Base seed of the initial states")->capture_default_str();
  add_variant_option(*cmd, args->variant);
  add_math_option(*cmd);
  cmd->add_option("--trace", args->trace, "Write a per-decision CSV trace to this file")->check(given_value());
  cmd->callback([args] {
    learn::FlightOptions options;
    options.episodes = args->episodes;
    options.seed = args->seed;
    options.variant = parse_variant_option(args->variant);
    const sim::BaselineController controller;
    const learn::FlightSummary s =
        fly_traced([&](const sim::Observation& o) { return controller.step(o); }, options, args->trace);
    std::printf("%s\n", learn::summary_json(s).c_str());
  });
}

}  // namespace lander::cli
