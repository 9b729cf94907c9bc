// Rescue search: is an episode that a controller failed savable at all? From the episode's initial
// state, command sequences are flown, each handing over to the baseline controller after its last
// command; the first one that lands shows that the episode was savable. Finding none is evidence,
// not proof, that no controller lands it: it bounds from above the landing rate any policy can
// reach on those initial states (docs/baseline.md, "Failures").
#pragma once
#include <cstdint>
#include <limits>

#include "lander/sim/episode.hpp"

namespace lander::learn {

struct RescueOptions {
  // Exhaustive part: every sequence of grid_depth decisions whose thrust and RCS each take one of
  // grid_levels evenly spaced values over their full ranges (grid_levels^(2 grid_depth) sequences).
  int grid_depth = 3;
  int grid_levels = 5;
  // Random part: `samples` sequences of `horizon` decisions, half of them bang-bang (each control at
  // one end of its range), half uniform over the ranges; drawn from `seed`.
  std::uint64_t samples = 100000;
  int horizon = 12;
  std::uint64_t seed = 1;
  sim::Variant variant = sim::Variant::original;
};

inline constexpr int kMaxRescueGridDepth = 6;
inline constexpr int kMaxRescueGridLevels = 9;
inline constexpr int kMaxRescueHorizon = 1200;
inline constexpr std::uint64_t kMaxRescueSamples = 100'000'000;

struct RescueResult {
  sim::Pose start;               // the world pose the search starts from, after initialisation
  bool landed = false;           // a sequence landed the episode
  std::uint64_t sequences = 0;   // sequences flown (up to and including the one that landed)
  double landing_return = -std::numeric_limits<double>::infinity();  // that flight's return
};

// The command of grid action `index`, 0 <= index < levels^2: thrust at level index / levels and RCS
// at level index % levels, each of `levels` evenly spaced values over its full range.
sim::Action rescue_grid_command(int index, int levels);
// The command of one sampled decision from draws u, v in (0, 1): uniform over the ranges, or
// bang-bang (each control at the end of its range its draw's half points to).
sim::Action rescue_sample_command(double u, double v, bool bang_bang);

// Throws std::invalid_argument naming the offending option.
void validate(const RescueOptions& options);

// Searches from Episode::reset(episode_seed) (the state `lander fly` and `lander baseline` start
// episode i from, with episode_seed = fw::derive_seed(seed, i)); the grid first, then the samples.
// Deterministic: the same options give the same result.
RescueResult search_rescue(std::uint64_t episode_seed, const RescueOptions& options);

}  // namespace lander::learn
