// Imitation: the baseline controller's commands fitted into the tile coder's two mu tables by
// DAgger (Ross, Gordon & Bagnell 2011) with least-mean-squares steps. It answers what the learner's
// representation can hold, apart from how well actor-critic finds it: the blob it makes flies greedy
// like any exported policy (docs/training.md, "What the tile coder can hold").
#pragma once
#include <cstdint>
#include <functional>

#include "lander/learn/actor_critic.hpp"
#include "lander/learn/coder.hpp"
#include "lander/learn/flight.hpp"

namespace lander::learn {

struct ImitateOptions {
  CoderOptions coder;     // the tile coder (the paper's by default)
  int rounds = 20;        // DAgger rounds
  int episodes = 2000;    // episodes flown per round
  double alpha = 0.1;     // LMS step on the unit-norm feature vector
  std::uint64_t seed = 1; // initial states and the mixing draws
  sim::Variant variant = sim::Variant::original;
};

inline constexpr int kMaxImitateRounds = 1000;
inline constexpr int kMaxImitateEpisodes = 10'000'000;

// One round as flown: the flights (by the mixture, learning as it goes) and the commands' fit.
struct ImitateRound {
  int round = 0;
  double beta = 1.0;          // the share of decisions the baseline's command was flown
  FlightSummary flown;
  double rms_thrust = 0.0;    // root mean square of (baseline - greedy) over the round's decisions, m/s^2
  double rms_rcs = 0.0;       // rad/s^2
};

// Throws std::invalid_argument naming the offending option.
void validate(const ImitateOptions& options);

// Round r flies options.episodes episodes (initial states from derive_seed(seed, r)); at every
// decision the greedy command clamp(mu) of the mirrored observation is computed, the baseline's
// command (mirrored likewise) is the target, and both mu tables take the step
// alpha (target - mu) f_j at every active feature j. The command flown is the baseline's with
// probability beta = 2^-r (round 0: the baseline flies), else the greedy one. The critic and sigma
// columns keep their initial values. Deterministic. Returns the table; on_round after each round.
ParameterTable imitate_baseline(const ImitateOptions& options,
                                const std::function<void(const ImitateRound&)>& on_round = {});

}  // namespace lander::learn
