#include "lander/learn/imitate.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "lander/fw/rng.hpp"
#include "lander/sim/baseline.hpp"

namespace lander::learn {

void validate(const ImitateOptions& o) {
  make_config(o.coder);  // throws for a bad coder option
  if (o.rounds < 1 || o.rounds > kMaxImitateRounds) {
    throw std::invalid_argument("--rounds must be in [1, " + std::to_string(kMaxImitateRounds) + "]");
  }
  if (o.episodes < 1 || o.episodes > kMaxImitateEpisodes) {
    throw std::invalid_argument("--episodes must be in [1, " + std::to_string(kMaxImitateEpisodes) + "]");
  }
  if (!(o.alpha > 0.0 && o.alpha <= 1.0)) throw std::invalid_argument("--alpha must be in (0, 1]");
}

ParameterTable imitate_baseline(const ImitateOptions& options, const std::function<void(const ImitateRound&)>& on_round) {
  validate(options);
  const TileCoder coder(make_config(options.coder));
  ParameterTable table(coder.layout().table_size, coder.weights().sum, AgentOptions{});
  const std::vector<double> weights = coder.feature_weights();
  std::vector<std::uint32_t> indices(coder.active());
  const ActorBounds thrust = thrust_bounds(), rcs = rcs_bounds();
  const sim::BaselineController baseline;
  ParamRow* rows = table.data();

  for (int round = 0; round < options.rounds; ++round) {
    ImitateRound report;
    report.round = round;
    report.beta = std::ldexp(1.0, -round);
    fw::Rng mixing(fw::derive_seed(options.seed ^ 0x696d697461746500u, static_cast<std::uint64_t>(round)));
    double sq_thrust = 0.0, sq_rcs = 0.0;
    std::uint64_t decisions = 0;
    const Controller mixture = [&](const sim::Observation& world) {
      // In the agent frame, as the learner and the firmware controller see it (SPEC 2), and summed
      // as they sum: the greedy commands are the blob's, bit for bit.
      const MuOutputs mu = mu_outputs(coder, rows, world, indices.data());
      const sim::Action target_world = baseline.step(world);
      const double target_thrust = std::clamp(target_world.thrust, thrust.a_min, thrust.a_max);
      const double target_rcs = std::clamp(mu.sign * target_world.rcs, rcs.a_min, rcs.a_max);
      const double greedy_thrust = std::clamp(mu.thrust, thrust.a_min, thrust.a_max);
      const double greedy_rcs = std::clamp(mu.rcs, rcs.a_min, rcs.a_max);
      sq_thrust += (target_thrust - greedy_thrust) * (target_thrust - greedy_thrust);
      sq_rcs += (target_rcs - greedy_rcs) * (target_rcs - greedy_rcs);
      ++decisions;
      const double step_thrust = options.alpha * (target_thrust - mu.thrust);
      const double step_rcs = options.alpha * (target_rcs - mu.rcs);
      for (std::size_t j = 0; j < indices.size(); ++j) {  // repeated indices accumulate (SPEC 3)
        ParamRow& row = rows[indices[j]];
        row.p[kThrustMu] = static_cast<Weight>(row.p[kThrustMu] + step_thrust * weights[j]);
        row.p[kRcsMu] = static_cast<Weight>(row.p[kRcsMu] + step_rcs * weights[j]);
      }
      const bool baseline_flies = mixing.uniform_open() < report.beta;
      const double fly_thrust = baseline_flies ? target_thrust : greedy_thrust;
      const double fly_rcs = baseline_flies ? target_rcs : greedy_rcs;
      return sim::Action{fly_thrust, mu.sign * fly_rcs};
    };
    FlightOptions flights;
    flights.episodes = options.episodes;
    flights.seed = fw::derive_seed(options.seed, static_cast<std::uint64_t>(round));
    flights.variant = options.variant;
    report.flown = fly(mixture, flights);
    report.rms_thrust = std::sqrt(sq_thrust / static_cast<double>(decisions));
    report.rms_rcs = std::sqrt(sq_rcs / static_cast<double>(decisions));
    if (on_round) on_round(report);
  }
  return table;
}

}  // namespace lander::learn
