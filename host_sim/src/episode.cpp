#include "lander/sim/episode.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "lander/fw/math.hpp"
#include "lander/fw/rng.hpp"
#include "lander/sim/host_math.hpp"

namespace lander::sim {

namespace {

// Standard normal by Marsaglia's polar method (the second variate is discarded: one call, one
// independent draw). A rejection loop, so it lives here and not in the bounded-loop firmware.
double standard_normal(fw::Rng& rng) {
  while (true) {
    const double u = 2.0 * rng.uniform() - 1.0;
    const double v = 2.0 * rng.uniform() - 1.0;
    const double s = u * u + v * v;
    if (s > 0.0 && s < 1.0) return u * fw::math::Portable::sqrt(-2.0 * fw::math::Portable::log(s) / s);
  }
}

}  // namespace

std::string_view to_string(Variant v) { return v == Variant::strict ? "strict" : "original"; }

std::optional<Variant> parse_variant(std::string_view name) {
  if (name == "original") return Variant::original;
  if (name == "strict") return Variant::strict;
  return std::nullopt;
}

std::string_view to_string(Outcome o) {
  switch (o) {
    case Outcome::flying: return "flying";
    case Outcome::landed: return "landed";
    case Outcome::crashed: return "crashed";
    case Outcome::timeout: return "timeout";
  }
  return "flying";
}

Episode::Episode(Variant variant, Frame frame) : variant_(variant), frame_(frame) {}

Pose Episode::initial_pose(fw::Rng& rng) {
  Pose p;
  const double magnitude = rng.uniform() * kInitialXMax;
  p.x = rng.coin() ? -magnitude : magnitude;
  p.y = rng.uniform() * kInitialYMax;  // raised to the ground by initialise() if needed
  p.theta = kInitialThetaSigma * standard_normal(rng);
  return p;
}

Observation Episode::reset(std::uint64_t seed) {
  rng_.reseed(seed);
  return reset(initial_pose(rng_));
}

Observation Episode::reset(const Pose& pose) {
  lander_.initialise(pose);
  ticks_ = 0;
  decisions_ = 0;
  done_ = false;
  outcome_ = Outcome::flying;
  fuel_ = 0.0;
  return begin();
}

// Starts a decision interval: fixes the mirror sign from x at the decision, clears the hold.
Observation Episode::begin() {
  mirror_sign_ = (frame_ == Frame::agent && lander_.position().x() < 0.0) ? -1.0 : 1.0;
  held_ = Action{};
  ticks_ = 0;
  return observation();
}

Observation Episode::observation() const {
  const Pose p = lander_.pose();
  const double s = (frame_ == Frame::agent && p.x < 0.0) ? -1.0 : 1.0;
  return {s * p.x, p.y, s * p.vx, p.vy, s * p.theta, s * p.omega};
}

namespace {
void require_finite(const Action& action) {
  if (!std::isfinite(action.thrust) || !std::isfinite(action.rcs)) {
    throw std::invalid_argument("action is not finite: thrust=" + std::to_string(action.thrust) +
                                " rcs=" + std::to_string(action.rcs));
  }
}
}  // namespace

void Episode::hold(const Action& action) {
  require_finite(action);
  if (done_) throw std::logic_error("the episode is over: call reset() first");
  if (ticks_ != 0) throw std::logic_error("hold() must be called at a decision, before its first tick()");
  held_.thrust = std::clamp(action.thrust, 0.0, constants::kThrustMax);
  held_.rcs = std::clamp(mirror_sign_ * action.rcs, -constants::kRcsMax, constants::kRcsMax);
}

std::optional<StepResult> Episode::tick() {
  if (done_) throw std::logic_error("the episode is over: call reset() first");
  if (awaiting_timeout()) throw std::logic_error("1,200 decisions done: the next step() is the timeout");
  lander_.step(held_.thrust, held_.rcs);
  fuel_ += lander_.applied_thrust() * constants::kDt;
  if (++ticks_ < kStepsPerDecision) return std::nullopt;
  return finish_decision();
}

StepResult Episode::finish_decision() {
  StepResult r;
  ++decisions_;
  const Pose pose = lander_.pose();
  if (std::abs(pose.x) > kOutOfBoundsX) lander_.latch_crash();
  const bool crashed = lander_.crashed();
  const bool settled = lander_.feet_in_contact() && lander_.velocity().norm() < kLandedSpeed;
  const bool landed = variant_ == Variant::strict ? settled && !crashed : settled;
  const bool terminal = crashed || landed;
  const double impact = lander_.breakage();

  r.reward = -0.01 * held_.thrust / constants::kThrustMax;  // the clipped thrust, held all interval
  if (terminal) r.reward -= std::abs(pose.x) / constants::kWidth;
  if (landed) r.reward += 1.0;
  // original: the impact penalty is charged only on decisions that did not land.
  if (variant_ == Variant::strict || !landed) {
    r.reward -= host_math::log10(1.0 + impact);
    lander_.reset_breakage();
  }

  r.terminated = terminal;
  r.info.landed = landed;
  r.info.crashed = crashed && !landed;
  r.info.impact = impact;
  r.info.x = pose.x;
  r.info.thrust_used = held_.thrust;
  r.info.pose = pose;
  if (terminal) {
    done_ = true;
    outcome_ = landed ? Outcome::landed : Outcome::crashed;
  }
  r.observation = begin();
  return r;
}

StepResult Episode::step(const Action& action) {
  if (awaiting_timeout()) {
    require_finite(action);
    StepResult r;
    r.observation = observation();
    r.reward = kTimeoutReward;
    r.truncated = true;
    r.info.x = lander_.position().x();
    r.info.pose = lander_.pose();
    done_ = true;
    outcome_ = Outcome::timeout;
    return r;
  }
  hold(action);
  for (int i = 0; i + 1 < kStepsPerDecision; ++i) tick();
  return *tick();
}

}  // namespace lander::sim
