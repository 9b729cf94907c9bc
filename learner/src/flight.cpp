#include "lander/learn/flight.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "lander/fw/rng.hpp"
#include "lander/learn/json_line.hpp"

namespace lander::learn {
namespace {

void write_row(std::ostream& out, int episode, int decision, const sim::Observation& obs, double thrust, double rcs,
               double reward, double impact) {
  std::string line = std::to_string(episode) + "," + std::to_string(decision) + "," +
                     JsonLine::number(decision * sim::kDecisionSeconds);
  for (double v : obs) line += "," + JsonLine::number(v);
  for (double v : {thrust, rcs, reward, impact}) line += "," + JsonLine::number(v);
  line += "\n";
  out << line;
}

}  // namespace

void write_trace_header(std::ostream& out) {
  out << "episode,decision,t,x,y,vx,vy,theta,omega,thrust,rcs,reward,impact\n";
}

FlightRecord fly_episode(const Controller& controller, sim::Variant variant, std::uint64_t episode_seed, int episode,
                         std::ostream* trace) {
  sim::Episode ep(variant, sim::Frame::world);
  sim::Observation obs = ep.reset(episode_seed);
  FlightRecord rec;
  while (!ep.done()) {
    const sim::Action cmd = controller(obs);
    sim::StepResult r;
    double thrust = 0.0, rcs = 0.0;
    if (ep.awaiting_timeout()) {
      r = ep.step(cmd);  // the timeout update: reward -1, no sim step
      thrust = std::clamp(cmd.thrust, 0.0, sim::constants::kThrustMax);
      rcs = std::clamp(cmd.rcs, -sim::constants::kRcsMax, sim::constants::kRcsMax);
    } else {
      ep.hold(cmd);
      std::optional<sim::StepResult> done;
      while (!done) done = ep.tick();
      r = *done;
      thrust = ep.lander().applied_thrust();  // as held: the clipped command
      rcs = ep.lander().applied_rcs();
      ++rec.decisions;
    }
    if (trace) write_row(*trace, episode, ep.decisions() - (r.truncated ? 0 : 1), obs, thrust, rcs, r.reward, r.info.impact);
    rec.ret += r.reward;
    rec.peak_impact = std::max(rec.peak_impact, r.info.impact);
    obs = r.observation;
  }
  rec.outcome = ep.outcome();
  rec.abs_x = std::abs(ep.lander().position().x());
  rec.on_ground = ep.lander().position().y() - sim::rest_height(ep.lander().theta()) <= kOnGroundClearance;
  rec.fuel = ep.fuel();
  return rec;
}

FlightSummary summarise(std::span<const FlightRecord> records) {
  FlightSummary s;
  s.episodes = static_cast<int>(records.size());
  if (records.empty()) return s;
  int landed = 0, crashed = 0, timeout = 0, timeout_on_ground = 0;
  for (const FlightRecord& r : records) {
    landed += r.outcome == sim::Outcome::landed;
    crashed += r.outcome == sim::Outcome::crashed;
    timeout += r.outcome == sim::Outcome::timeout;
    timeout_on_ground += r.outcome == sim::Outcome::timeout && r.on_ground;
    s.mean_abs_x += r.abs_x;
    s.mean_impact += r.peak_impact;
    s.mean_fuel += r.fuel;
    s.mean_return += r.ret;
  }
  const double n = static_cast<double>(records.size());
  s.landing_rate = landed / n;
  s.crash_rate = crashed / n;
  s.timeout_rate = timeout / n;
  s.timeout_on_ground_rate = timeout_on_ground / n;
  s.mean_abs_x /= n;
  s.mean_impact /= n;
  s.mean_fuel /= n;
  s.mean_return /= n;
  return s;
}

std::string summary_json(const FlightSummary& s) {
  JsonLine j;
  j.add("episodes", s.episodes)
      .add("landing_rate", s.landing_rate)
      .add("crash_rate", s.crash_rate)
      .add("timeout_rate", s.timeout_rate)
      .add("mean_abs_x", s.mean_abs_x)
      .add("mean_impact", s.mean_impact)
      .add("mean_fuel", s.mean_fuel)
      .add("mean_return", s.mean_return)
      .add("timeout_on_ground_rate", s.timeout_on_ground_rate);
  return j.str();
}

FlightSummary fly(const Controller& controller, const FlightOptions& options) {
  if (options.episodes <= 0) throw std::invalid_argument("fly: the number of episodes must be positive");
  if (!controller) throw std::invalid_argument("fly: no controller");
  if (options.trace) write_trace_header(*options.trace);
  std::vector<FlightRecord> records;
  records.reserve(static_cast<std::size_t>(options.episodes));
  for (int i = 0; i < options.episodes; ++i) {
    if (options.begin_episode) options.begin_episode(i);
    records.push_back(fly_episode(controller, options.variant,
                                  fw::derive_seed(options.seed, static_cast<std::uint64_t>(i)), i, options.trace));
    if (options.trace && !*options.trace) throw std::runtime_error("fly: writing the trace failed");  // stop early
  }
  // The last rows are still in the stream's buffer: only the flush shows whether they were written.
  if (options.trace && !options.trace->flush()) throw std::runtime_error("fly: writing the trace failed");
  return summarise(records);
}

}  // namespace lander::learn
