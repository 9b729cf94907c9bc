#include "lander/learn/rescue.hpp"

#include <stdexcept>
#include <string>

#include "lander/fw/rng.hpp"
#include "lander/sim/baseline.hpp"

namespace lander::learn {

namespace {

struct RescueSearch {
  const RescueOptions& options;
  sim::BaselineController baseline;
  RescueResult result;

  // Flies the rest of the episode with the baseline; true if it lands.
  bool hand_over(sim::Episode& ep, sim::Observation obs, double ret) {
    while (!ep.done()) {
      const sim::StepResult r = ep.step(baseline.step(obs));
      ret += r.reward;
      obs = r.observation;
    }
    return finished(ep, ret);
  }
  bool finished(const sim::Episode& ep, double ret) {
    ++result.sequences;
    if (ep.outcome() != sim::Outcome::landed) return false;
    result.landed = true;
    result.landing_return = ret;
    return true;
  }
  // Depth-first over the grid, each prefix flown once (the episode is copied at every branch).
  bool grid(const sim::Episode& ep, const sim::Observation& obs, double ret, int depth) {
    if (ep.done()) return finished(ep, ret);
    if (depth == options.grid_depth) {
      sim::Episode rest = ep;
      return hand_over(rest, obs, ret);
    }
    const int actions = options.grid_levels * options.grid_levels;
    for (int a = 0; a < actions; ++a) {
      sim::Episode next = ep;
      const sim::StepResult r = next.step(rescue_grid_command(a, options.grid_levels));
      if (grid(next, r.observation, ret + r.reward, depth + 1)) return true;
    }
    return false;
  }
  bool sample(const sim::Episode& start, const sim::Observation& start_obs, fw::Rng& rng, bool bang_bang) {
    sim::Episode ep = start;
    sim::Observation obs = start_obs;
    double ret = 0.0;
    for (int d = 0; d < options.horizon && !ep.done(); ++d) {
      const double u = rng.uniform_open(), v = rng.uniform_open();
      const sim::StepResult r = ep.step(rescue_sample_command(u, v, bang_bang));
      ret += r.reward;
      obs = r.observation;
    }
    return hand_over(ep, obs, ret);
  }
};

// The command at shares t, r in [0, 1] of the thrust and RCS ranges.
sim::Action command_at(double t, double r) {
  return {t * sim::constants::kThrustMax, (2.0 * r - 1.0) * sim::constants::kRcsMax};
}

}  // namespace

sim::Action rescue_grid_command(int index, int levels) {
  return command_at(static_cast<double>(index / levels) / (levels - 1), static_cast<double>(index % levels) / (levels - 1));
}

sim::Action rescue_sample_command(double u, double v, bool bang_bang) {
  if (bang_bang) return command_at(u < 0.5 ? 0.0 : 1.0, v < 0.5 ? 0.0 : 1.0);
  return command_at(u, v);
}

void validate(const RescueOptions& o) {
  if (o.grid_depth < 0 || o.grid_depth > kMaxRescueGridDepth) {
    throw std::invalid_argument("grid depth must be in [0, " + std::to_string(kMaxRescueGridDepth) + "]");
  }
  if (o.grid_levels < 2 || o.grid_levels > kMaxRescueGridLevels) {
    throw std::invalid_argument("grid levels must be in [2, " + std::to_string(kMaxRescueGridLevels) + "]");
  }
  if (o.samples > kMaxRescueSamples) throw std::invalid_argument("samples must be at most " + std::to_string(kMaxRescueSamples));
  if (o.horizon < 1 || o.horizon > kMaxRescueHorizon) {
    throw std::invalid_argument("horizon must be in [1, " + std::to_string(kMaxRescueHorizon) + "]");
  }
}

RescueResult search_rescue(std::uint64_t episode_seed, const RescueOptions& options) {
  validate(options);
  RescueSearch s{options, sim::BaselineController(), {}};
  sim::Episode start(options.variant, sim::Frame::world);
  const sim::Observation obs = start.reset(episode_seed);
  s.result.start = start.lander().pose();
  if (s.grid(start, obs, 0.0, 0)) return s.result;
  fw::Rng rng(fw::derive_seed(options.seed, episode_seed));
  for (std::uint64_t i = 0; i < options.samples; ++i) {
    if (s.sample(start, obs, rng, i % 2 == 1)) break;
  }
  return s.result;
}

}  // namespace lander::learn
