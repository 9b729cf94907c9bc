// The episode (SPEC 2): 10 sim steps per decision with the action held, mirroring, the crash and
// landing rules, the reward, the 600 s timeout and the initial-state distribution, in two variants.
// A reset/step interface in the style of RL environments, plus a 20 Hz hold/tick interface for
// controller-in-the-loop runs.
#pragma once
#include <cstdint>
#include <optional>
#include <string_view>

#include "lander/fw/rng.hpp"
#include "lander/fw/tile_coder.hpp"
#include "lander/sim/lander.hpp"

namespace lander::sim {

using Observation = fw::Observation;  // (x, y, vx, vy, theta, omega)

inline constexpr int kStepsPerDecision = 10;
inline constexpr int kMaxDecisions = 1200;  // 600 s at 2 Hz
inline constexpr double kDecisionSeconds = kStepsPerDecision * constants::kDt;
inline constexpr double kOutOfBoundsX = 100.0;
inline constexpr double kLandedSpeed = 0.1;
inline constexpr double kTimeoutReward = -1.0;
inline constexpr double kInitialXMax = 30.0 - 1e-8;
inline constexpr double kInitialYMax = 20.0 - 1e-8;
inline constexpr double kInitialThetaSigma = 3.141592653589793238462643383279502884 / 8;

// Which flag wins when a lander crashes and then settles (the paper's text does not say).
enum class Variant : std::uint8_t {
  original,  // the semantics behind the paper's figures: such a decision is a landing
  strict,    // the text read literally: a crashed lander never lands
};
std::string_view to_string(Variant v);
std::optional<Variant> parse_variant(std::string_view name);

// Agent frame: observations are mirrored to x >= 0 and the RCS command is negated back (SPEC 2).
// World frame: no mirroring, for controllers that mirror themselves and for scripted flights.
enum class Frame : std::uint8_t { agent, world };

enum class Outcome : std::uint8_t { flying, landed, crashed, timeout };
std::string_view to_string(Outcome o);

struct Action {
  double thrust = 0.0;  // m/s^2, clipped to [0, T_max]
  double rcs = 0.0;     // rad/s^2, clipped to [-R_max, R_max]
};

struct StepInfo {
  bool landed = false;        // the decision ended in a landing (per the variant)
  bool crashed = false;       // the lander is crashed (per the variant)
  double impact = 0.0;        // breakage built up since the previous decision
  double x = 0.0;             // world x at the decision, after the interval
  double thrust_used = 0.0;   // applied (clipped) thrust over the interval, m/s^2
  Pose pose;                  // world-frame state after the interval
};

struct StepResult {
  Observation observation{};  // the next observation (in the episode's frame)
  double reward = 0.0;
  bool terminated = false;  // landed or crashed
  bool truncated = false;   // the 600 s timeout: reward exactly -1 on the same state, no sim step
  StepInfo info;
  bool done() const { return terminated || truncated; }
};

class Episode {
 public:
  explicit Episode(Variant variant = Variant::original, Frame frame = Frame::agent);

  // Draws the SPEC 2 initial state from `seed` and initialises the lander.
  Observation reset(std::uint64_t seed);
  // Initialises at a given world pose (raised to the ground if needed, plus one zero-thrust step).
  Observation reset(const Pose& pose);
  static Pose initial_pose(fw::Rng& rng);

  // One decision: the action held for 10 sim steps (or the timeout update after 1,200 decisions).
  // Throws std::invalid_argument for a non-finite action, std::logic_error after the end.
  StepResult step(const Action& action);

  // 20 Hz interface: hold() sets the command for the current decision interval (validated, clipped,
  // and un-mirrored in the agent frame); tick() runs one sim step and, after the interval's 10th,
  // returns the decision's result. step() is hold() plus ten tick()s.
  void hold(const Action& action);
  std::optional<StepResult> tick();

  // 1,200 decisions are done and none was terminal: the next step() is the timeout update.
  bool awaiting_timeout() const { return decisions_ == kMaxDecisions && !done_; }
  bool done() const { return done_; }
  Outcome outcome() const { return outcome_; }
  int decisions() const { return decisions_; }
  int ticks_in_decision() const { return ticks_; }
  Observation observation() const;
  const Lander& lander() const { return lander_; }
  Variant variant() const { return variant_; }
  Frame frame() const { return frame_; }
  double fuel() const { return fuel_; }  // applied thrust integrated over time: delta-v, m/s

 private:
  StepResult finish_decision();
  Observation begin();

  Lander lander_;
  Variant variant_;
  Frame frame_;
  fw::Rng rng_;
  Action held_;               // world-frame, clipped
  double mirror_sign_ = 1.0;  // RCS sign for this interval, fixed at the decision
  int ticks_ = 0;
  int decisions_ = 0;
  bool done_ = true;
  Outcome outcome_ = Outcome::flying;
  double fuel_ = 0.0;
};

}  // namespace lander::sim
