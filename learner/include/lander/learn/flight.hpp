// Controller-in-the-loop flights: a controller flies N episodes of SPEC 2 in the world frame through
// the 20 Hz hold()/tick() interface, and the flights are summarised (and optionally traced to CSV).
// Any controller plugs in: the classical baseline, and later the frozen learned policy.
#pragma once
#include <cstdint>
#include <functional>
#include <iosfwd>
#include <span>
#include <string>

#include "lander/sim/episode.hpp"

namespace lander::learn {

// Called once per decision (2 Hz) with the WORLD-frame observation; returns a world-frame command
// that is held for the decision's 10 sim steps.
using Controller = std::function<sim::Action(const sim::Observation&)>;

struct FlightOptions {
  int episodes = 200;
  std::uint64_t seed = 1;  // episode i starts from Episode::reset(fw::derive_seed(seed, i))
  sim::Variant variant = sim::Variant::original;
  // Called before each episode with its index, for controllers that keep state; may be empty.
  std::function<void(int episode)> begin_episode;
  // Per-decision CSV trace (see write_trace_header); nullptr for none.
  std::ostream* trace = nullptr;
};

// One episode's result.
struct FlightRecord {
  sim::Outcome outcome = sim::Outcome::flying;
  double abs_x = 0.0;        // |x| at the end (after the last decision)
  double peak_impact = 0.0;  // largest breakage over the episode, initialisation step included
  double fuel = 0.0;         // Episode::fuel(): delta-v, m/s
  double ret = 0.0;          // undiscounted return, the timeout's -1 included
  int decisions = 0;         // ordinary decisions flown (the timeout update not counted)
  // The lowest collider within kOnGroundClearance of the ground at the end: for a timeout, a lander
  // that ran out of time standing (on one leg, say) rather than in the air.
  bool on_ground = false;
};

// How close to y = 0 the lowest collider must be for FlightRecord::on_ground (m).
inline constexpr double kOnGroundClearance = 0.01;

struct FlightSummary {
  int episodes = 0;
  double landing_rate = 0.0;
  double crash_rate = 0.0;
  double timeout_rate = 0.0;
  double timeout_on_ground_rate = 0.0;  // timed out with FlightRecord::on_ground: part of timeout_rate
  double mean_abs_x = 0.0;
  double mean_impact = 0.0;  // mean over episodes of the episode's peak impact stress
  double mean_fuel = 0.0;
  double mean_return = 0.0;
};

// CSV columns, one row per decision (the timeout update included): the state the controller saw at
// the decision (t = decision * 0.5 s), the command as held (clipped to the actuator ranges), and the
// decision's reward and impact (breakage since the previous decision).
void write_trace_header(std::ostream& out);

// Flies one episode from Episode::reset(episode_seed). `episode` only labels trace rows.
FlightRecord fly_episode(const Controller& controller, sim::Variant variant, std::uint64_t episode_seed,
                         int episode = 0, std::ostream* trace = nullptr);

// Flies options.episodes episodes (> 0, else std::invalid_argument) and summarises them; writes the
// trace header first when tracing, flushes the trace at the end, and throws std::runtime_error as
// soon as the trace stream has failed.
FlightSummary fly(const Controller& controller, const FlightOptions& options);

// The summary of a set of records (the arithmetic of fly(), exposed for tests).
FlightSummary summarise(std::span<const FlightRecord> records);

// The summary as the one JSON line `lander fly` and `lander baseline` print.
std::string summary_json(const FlightSummary& summary);

}  // namespace lander::learn
