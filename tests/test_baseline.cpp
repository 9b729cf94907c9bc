// The controller-in-the-loop flight harness (learner/flight.hpp) and the classical baseline
// controller (host_sim/baseline.hpp).
#include <catch2/catch.hpp>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "lander/fw/rng.hpp"
#include "lander/learn/flight.hpp"
#include "lander/learn/rescue.hpp"
#include "lander/sim/baseline.hpp"

// Counting operator new, for the controller's no-heap check (this executable only).
namespace {
std::atomic<long> g_news{0};
}  // namespace
void* operator new(std::size_t n) {
  g_news.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
// The nothrow forms too, so that every replaced delete frees what malloc allocated.
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  g_news.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

using namespace lander;
using namespace lander::sim::constants;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {

learn::Controller baseline(const sim::BaselineGains& gains = {}) {
  return [c = sim::BaselineController(gains)](const sim::Observation& o) { return c.step(o); };
}

std::vector<std::vector<double>> parse_csv(const std::string& text) {
  std::vector<std::vector<double>> rows;
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::istringstream fields(line);
    std::string f;
    while (std::getline(fields, f, ',')) row.push_back(std::stod(f));
    rows.push_back(row);
  }
  return rows;
}

// A controller that never starts the final descent: it hovers near x = 0 until the timeout.
sim::BaselineGains hover_forever() {
  sim::BaselineGains g;
  g.aligned_x = 1e-12;
  g.aligned_vx = 1e-12;
  g.hold_clearance = 5.0;
  return g;
}

}  // namespace

TEST_CASE("flight: the 20 Hz schedule flies exactly what step() flies, and the trace records it") {
  const learn::Controller ctl = baseline();
  for (sim::Variant variant : {sim::Variant::original, sim::Variant::strict}) {
    for (std::uint64_t i = 0; i < 6; ++i) {
      const std::uint64_t seed = fw::derive_seed(3, i);
      std::ostringstream trace;
      learn::write_trace_header(trace);
      const learn::FlightRecord rec = learn::fly_episode(ctl, variant, seed, static_cast<int>(i), &trace);
      const auto rows = parse_csv(trace.str());

      sim::Episode ep(variant, sim::Frame::world);
      sim::Observation obs = ep.reset(seed);
      double ret = 0.0, peak = 0.0;
      std::size_t d = 0;
      while (!ep.done()) {
        const sim::Action a = ctl(obs);
        const sim::StepResult r = ep.step(a);
        REQUIRE(d < rows.size());
        const auto& row = rows[d];
        REQUIRE(row.size() == 13);
        CHECK(row[0] == static_cast<double>(i));
        CHECK(row[1] == static_cast<double>(d));
        CHECK(row[2] == static_cast<double>(d) * 0.5);
        for (std::size_t k = 0; k < 6; ++k) CHECK(row[3 + k] == obs[k]);
        CHECK(row[9] == std::clamp(a.thrust, 0.0, kThrustMax));
        CHECK(row[10] == std::clamp(a.rcs, -kRcsMax, kRcsMax));
        CHECK(row[11] == r.reward);
        CHECK(row[12] == r.info.impact);
        ret += r.reward;
        peak = std::max(peak, r.info.impact);
        obs = r.observation;
        ++d;
      }
      CHECK(rows.size() == d);
      CHECK(rec.ret == ret);
      CHECK(rec.peak_impact == peak);
      CHECK(rec.outcome == ep.outcome());
      CHECK(rec.decisions == ep.decisions());
      CHECK(rec.fuel == ep.fuel());
      CHECK(rec.abs_x == std::abs(ep.lander().position().x()));
    }
  }
}

TEST_CASE("flight: the timeout update is flown, traced and counted") {
  std::ostringstream trace;
  learn::FlightOptions options;
  options.episodes = 1;
  options.seed = 5;
  options.trace = &trace;
  const learn::FlightSummary s = learn::fly(baseline(hover_forever()), options);
  CHECK(s.timeout_rate == 1.0);
  CHECK(s.timeout_on_ground_rate == 0.0);  // in the air, 5 m up
  CHECK(s.landing_rate == 0.0);
  CHECK(s.crash_rate == 0.0);
  const auto rows = parse_csv(trace.str());
  REQUIRE(rows.size() == sim::kMaxDecisions + 1);
  const auto& last = rows.back();
  CHECK(last[1] == sim::kMaxDecisions);
  CHECK(last[2] == 600.0);
  CHECK(last[11] == -1.0);
  CHECK(last[12] == 0.0);
  double ret = 0.0;
  for (const auto& r : rows) ret += r[11];
  CHECK_THAT(s.mean_return, WithinAbs(ret, 1e-9));
  // The fuel is the applied thrust integrated over 600 s of hovering: about g per second.
  CHECK_THAT(s.mean_fuel, WithinRel(kGravity * 600.0, 0.02));
}

TEST_CASE("flight: a timeout standing on one leg is on the ground") {
  // The stance the learned policies' greedy timeouts end in (docs/training.md): from a start on the
  // ground, leaning on one leg at about 0.39 rad, held there by less thrust than g (less still as
  // the lean grows) and the RCS.
  const learn::Controller lean = [](const sim::Observation& o) {
    const double error = o[4] - 0.39;
    return sim::Action{std::max(0.0, 1.1 - 5.0 * (error + o[5])), std::clamp(-error - 2.0 * o[5], -kRcsMax, kRcsMax)};
  };
  std::uint64_t seed = 0;
  for (std::uint64_t i = 0;; ++i) {  // the first initial state on the ground, tilted the right way
    REQUIRE(i < 1000);
    seed = fw::derive_seed(11, i);
    sim::Episode ep(sim::Variant::original, sim::Frame::world);
    const sim::Observation o = ep.reset(seed);
    if (o[1] <= sim::rest_height(o[4]) + learn::kOnGroundClearance && o[4] > 0.3 && o[4] < 0.5) break;
  }
  const learn::FlightRecord rec = learn::fly_episode(lean, sim::Variant::original, seed, 0, nullptr);
  CHECK(rec.outcome == sim::Outcome::timeout);
  CHECK(rec.on_ground);
  const learn::FlightRecord recs[] = {rec, {sim::Outcome::landed, 0.5, 0.1, 30.0, 0.9, 40, true},
                                      {sim::Outcome::timeout, 2.0, 0.0, 1000.0, -6.0, 1200, false}};
  const learn::FlightSummary s = learn::summarise(recs);
  CHECK(s.timeout_rate == Approx(2.0 / 3));
  CHECK(s.timeout_on_ground_rate == Approx(1.0 / 3));  // a landing on the ground is no timeout
  CHECK(learn::summary_json(s).find(",\"timeout_on_ground_rate\":") != std::string::npos);
}

TEST_CASE("flight: the summary is the mean of the episodes' records") {
  const learn::FlightRecord recs[] = {
      {sim::Outcome::landed, 0.5, 0.1, 30.0, 0.9, 40},
      {sim::Outcome::landed, 1.5, 0.3, 20.0, 0.7, 30},
      {sim::Outcome::crashed, 10.0, 5000.0, 10.0, -5.0, 8},
      {sim::Outcome::timeout, 2.0, 0.0, 1000.0, -6.0, 1200},
  };
  const learn::FlightSummary s = learn::summarise(recs);
  CHECK(s.episodes == 4);
  CHECK(s.landing_rate == 0.5);
  CHECK(s.crash_rate == 0.25);
  CHECK(s.timeout_rate == 0.25);
  CHECK_THAT(s.mean_abs_x, WithinAbs(14.0 / 4, 1e-15));
  CHECK_THAT(s.mean_impact, WithinAbs(5000.4 / 4, 1e-12));
  CHECK_THAT(s.mean_fuel, WithinAbs(1060.0 / 4, 1e-12));
  CHECK_THAT(s.mean_return, WithinAbs(-9.4 / 4, 1e-15));

  // fly() seeds episode i with derive_seed(seed, i) and summarises exactly those episodes.
  const learn::Controller ctl = baseline();
  learn::FlightOptions options;
  options.episodes = 7;
  options.seed = 11;
  options.variant = sim::Variant::strict;
  std::vector<learn::FlightRecord> mine;
  for (int i = 0; i < options.episodes; ++i) {
    mine.push_back(learn::fly_episode(ctl, options.variant, fw::derive_seed(11, static_cast<std::uint64_t>(i))));
  }
  const learn::FlightSummary a = learn::fly(ctl, options), b = learn::summarise(mine);
  CHECK(a.episodes == 7);
  CHECK(a.landing_rate == b.landing_rate);
  CHECK(a.crash_rate == b.crash_rate);
  CHECK(a.timeout_rate == b.timeout_rate);
  CHECK(a.mean_abs_x == b.mean_abs_x);
  CHECK(a.mean_impact == b.mean_impact);
  CHECK(a.mean_fuel == b.mean_fuel);
  CHECK(a.mean_return == b.mean_return);
  CHECK(a.landing_rate + a.crash_rate + a.timeout_rate == 1.0);

  options.episodes = 0;
  CHECK_THROWS_AS(learn::fly(ctl, options), std::invalid_argument);
  options.episodes = 1;
  CHECK_THROWS_AS(learn::fly(learn::Controller{}, options), std::invalid_argument);
}

TEST_CASE("flight: the same seed gives the same summary") {
  learn::FlightOptions options;
  options.episodes = 20;
  options.seed = 42;
  const learn::FlightSummary a = learn::fly(baseline(), options), b = learn::fly(baseline(), options);
  CHECK(a.landing_rate == b.landing_rate);
  CHECK(a.mean_abs_x == b.mean_abs_x);
  CHECK(a.mean_impact == b.mean_impact);
  CHECK(a.mean_fuel == b.mean_fuel);
  CHECK(a.mean_return == b.mean_return);
  options.seed = 43;
  const learn::FlightSummary c = learn::fly(baseline(), options);
  CHECK(c.mean_return != a.mean_return);
  CHECK(c.mean_fuel != a.mean_fuel);
}

TEST_CASE("baseline: it lands almost every standard episode, near x = 0 and softly") {
  // Measured (docs/baseline.md): over 10,000 episodes 99.92 % land and the 0.08 % that crash start
  // tilted beyond the point where any thrust still lifts the lander (unsavable); over landed episodes
  // the mean |x| is 0.05 m and the mean peak impact 0.021. Over 300 episodes the expected number of
  // crashes is 0.24, so 98 % (6 crashes) has a wide margin and still catches any real regression.
  const learn::Controller ctl = baseline();
  const int n = 300;
  std::vector<learn::FlightRecord> recs;
  double landed_x = 0.0, landed_impact = 0.0;
  int landed = 0;
  for (int i = 0; i < n; ++i) {
    recs.push_back(learn::fly_episode(ctl, sim::Variant::original, fw::derive_seed(2024, static_cast<std::uint64_t>(i))));
    if (recs.back().outcome == sim::Outcome::landed) {
      ++landed;
      landed_x += recs.back().abs_x;
      landed_impact += recs.back().peak_impact;
    }
  }
  const learn::FlightSummary s = learn::summarise(recs);
  CHECK(s.landing_rate >= 0.98);
  CHECK(s.timeout_rate == 0.0);
  REQUIRE(landed > 0);
  CHECK(landed_x / landed < 0.2);        // measured 0.05 m
  CHECK(landed_impact / landed < 0.06);  // measured 0.021 (a 0.06 m/s level touchdown)
  CHECK(s.mean_fuel < 40.0);             // measured 32.9 m/s: about 20 s of flight
}

TEST_CASE("baseline: commands are finite, in range and allocation-free") {
  const sim::BaselineController c;
  fw::Rng rng(7);
  std::vector<sim::Observation> states;
  for (int i = 0; i < 2000; ++i) {
    states.push_back({rng.uniform(-120, 120), rng.uniform(0, 40), rng.uniform(-15, 15), rng.uniform(-15, 15),
                      rng.uniform(-7, 7), rng.uniform(-3, 3)});
  }
  const long before = g_news.load();
  std::vector<sim::Action> out(states.size());
  const long reserved = g_news.load();
  for (std::size_t i = 0; i < states.size(); ++i) out[i] = c.step(states[i]);
  CHECK(g_news.load() == reserved);
  CHECK(reserved - before == 1);  // the vector itself
  for (std::size_t i = 0; i < states.size(); ++i) {
    const sim::Action& a = out[i];
    REQUIRE(std::isfinite(a.thrust));
    REQUIRE(std::isfinite(a.rcs));
    CHECK(a.thrust >= 0.0);
    CHECK(a.thrust <= kThrustMax);
    CHECK(std::abs(a.rcs) <= kRcsMax);
  }
}

TEST_CASE("baseline: mirror-symmetric commands") {
  // Mirrored state, mirrored RCS, same thrust. Tilts stay below 0.8 rad, where a leg is the lowest
  // point (the cabin colliders are not symmetric), and the legs' 0.9 mm asymmetry reaches the command
  // through the ground clearance; a sign error would show as 2 |rcs|.
  const sim::BaselineController c;
  fw::Rng rng(8);
  for (int i = 0; i < 2000; ++i) {
    const sim::Observation o{rng.uniform(-120, 120), rng.uniform(0, 40), rng.uniform(-15, 15), rng.uniform(-15, 15),
                             rng.uniform(-0.8, 0.8), rng.uniform(-3, 3)};
    const sim::Action a = c.step(o);
    const sim::Action m = c.step({-o[0], o[1], -o[2], o[3], -o[4], -o[5]});
    CHECK_THAT(m.thrust, WithinAbs(a.thrust, 1e-2));
    CHECK_THAT(m.rcs, WithinAbs(-a.rcs, 1e-2));
  }
}

namespace {

// docs/baseline.md's control law, transcribed: profile(e; k, a, cap) = -sign(e) min(k|e|, sqrt(2a|e|), cap).
double documented_profile(double e, double k, double a, double cap) {
  const double r = std::min({k * std::abs(e), std::sqrt(2.0 * a * std::abs(e)), cap});
  return e < 0.0 ? r : -r;
}
sim::Action documented_law(const sim::BaselineGains& k, const sim::Observation& o) {
  const double x = o[0], y = o[1], vx = o[2], vy = o[3], theta = o[4], omega = o[5];
  const double c = y - sim::rest_height(theta);
  const double vx_ref = documented_profile(x, k.k_x / k.k_vx, k.x_brake, k.vx_max);
  const double tilt = k.tilt_max * std::clamp(c / k.level_clearance, 0.0, 1.0);
  const double theta_ref = std::clamp(k.k_vx * (vx - vx_ref), -tilt, tilt);
  const double omega_ref = documented_profile(std::remainder(theta - theta_ref, 2.0 * M_PI), k.k_theta / k.k_omega,
                                              k.attitude_brake, INFINITY);
  const double rcs = std::clamp(k.k_omega * (omega_ref - omega), -kRcsMax, kRcsMax);
  const double miss = std::max(std::abs(x) / k.aligned_x, std::abs(vx) / k.aligned_vx);
  const double f = std::clamp((1.0 + k.align_band - miss) / k.align_band, 0.0, 1.0);
  const double goal = k.hold_clearance * (1.0 - f);
  const double vy_ref = documented_profile(c - goal, k.descent_gain, k.descent_brake, k.descent_speed_max) - k.touchdown_speed * f;
  const double ay = std::max(0.0, kGravity + (vy_ref - vy) / k.vertical_tau);
  return {std::clamp(ay / std::max(std::cos(theta), k.min_cos), 0.0, kThrustMax), rcs};
}

}  // namespace

TEST_CASE("baseline: every command is docs/baseline.md's control law, in every regime of its clamps") {
  const sim::BaselineController c;
  const sim::BaselineGains k;
  fw::Rng rng(11);
  // Regimes the states must reach, so that each clamp and each branch of the law is exercised.
  int partial_final = 0, full_final = 0, low_tilt_limit = 0, tilt_limited = 0, wrapped = 0, braking = 0, capped = 0,
      rcs_saturated = 0, thrust_saturated = 0, cos_limited = 0;
  for (int i = 0; i < 6000; ++i) {
    // A third far away, a third close in (final descent), a third near the ground and nearly aligned.
    const int kind = i % 3;
    const double span = kind == 0 ? 150.0 : kind == 1 ? 8.0 : 0.8;
    const sim::Observation o{rng.uniform(-span, span), kind == 2 ? rng.uniform(0.0, 3.0) : rng.uniform(0.0, 40.0),
                             rng.uniform(-span, span) * (kind == 0 ? 0.1 : 0.5), rng.uniform(-6, 6),
                             kind == 0 ? rng.uniform(-7, 7) : rng.uniform(-0.6, 0.6), rng.uniform(-1.5, 1.5)};
    const sim::Action a = c.step(o);
    const sim::Action r = documented_law(k, o);
    INFO(i << ": " << o[0] << " " << o[1] << " " << o[2] << " " << o[3] << " " << o[4] << " " << o[5]);
    REQUIRE_THAT(a.thrust, WithinAbs(r.thrust, 1e-12));
    REQUIRE_THAT(a.rcs, WithinAbs(r.rcs, 1e-12));
    const double miss = std::max(std::abs(o[0]) / k.aligned_x, std::abs(o[2]) / k.aligned_vx);
    partial_final += miss > 1.0 && miss < 1.0 + k.align_band;
    full_final += miss < 1.0;
    const double clearance = o[1] - sim::rest_height(o[4]);
    low_tilt_limit += clearance > 0.0 && clearance < k.level_clearance;
    tilt_limited += clearance > k.level_clearance && std::abs(k.k_vx * o[2]) > k.tilt_max + 1.0;
    wrapped += std::abs(o[4]) > 4.0;
    braking += std::abs(o[0]) > 60.0;
    capped += std::abs(o[0]) > 100.0;
    rcs_saturated += std::abs(r.rcs) == kRcsMax;
    thrust_saturated += r.thrust == kThrustMax;
    cos_limited += std::cos(o[4]) < k.min_cos;
  }
  for (int n : {partial_final, full_final, low_tilt_limit, tilt_limited, wrapped, braking, capped, rcs_saturated,
                thrust_saturated, cos_limited}) {
    CHECK(n > 20);
  }
}

// The rescue search (lander/learn/rescue.hpp): what it finds on episodes whose fate is known.
TEST_CASE("the rescue search lands a savable episode, and finds nothing for a lander tipping on one leg") {
  // Episode 0 of seed 1 starts in the air: any first command followed by the baseline lands it.
  learn::RescueOptions small;
  small.grid_depth = 1;
  small.grid_levels = 2;
  small.samples = 0;
  const learn::RescueResult saved = learn::search_rescue(fw::derive_seed(1, 0), small);
  CHECK(saved.landed);
  CHECK(saved.sequences == 1);
  CHECK(saved.landing_return > 0.0);
  CHECK(saved.landing_return <= 1.0);

  // Episode 1782 of seed 1 starts on the ground tilted by 1.42 rad: past the tipping angle, and
  // T_max cos(theta) < g. The baseline crashes it (docs/baseline.md, "Failures"); so does every
  // sequence tried, and all of them are flown.
  sim::Episode start(sim::Variant::original, sim::Frame::world);
  start.reset(fw::derive_seed(1, 1782));
  REQUIRE(start.lander().theta() == Approx(1.42).margin(0.01));
  learn::RescueOptions search;
  search.grid_depth = 2;
  search.grid_levels = 3;
  search.samples = 2000;
  const learn::RescueResult lost = learn::search_rescue(fw::derive_seed(1, 1782), search);
  CHECK_FALSE(lost.landed);
  CHECK(lost.sequences == 81 + 2000);
  CHECK(std::isinf(lost.landing_return));
  // It reports the pose it started from: the episode's, after initialisation.
  CHECK(lost.start.x == start.lander().position().x());
  CHECK(lost.start.y == start.lander().position().y());
  CHECK(lost.start.theta == start.lander().theta());

  // The baseline alone (grid depth 0) is the first sequence: it lands what the baseline lands.
  learn::RescueOptions baseline_only;
  baseline_only.grid_depth = 0;
  baseline_only.samples = 0;
  const sim::BaselineController baseline;
  for (int i = 0; i < 20; ++i) {
    const std::uint64_t seed = fw::derive_seed(1, static_cast<std::uint64_t>(i));
    const learn::FlightRecord flown =
        learn::fly_episode([&](const sim::Observation& o) { return baseline.step(o); }, sim::Variant::original, seed);
    const learn::RescueResult r = learn::search_rescue(seed, baseline_only);
    CHECK(r.sequences == 1);
    CHECK(r.landed == (flown.outcome == sim::Outcome::landed));
    if (r.landed) CHECK(r.landing_return == flown.ret);
  }
}

TEST_CASE("the rescue search is deterministic and checks its options") {
  learn::RescueOptions o;
  o.grid_depth = 1;
  o.samples = 300;
  o.seed = 5;
  // Episode 6229 of seed 1: another of the baseline's crashes; the random part runs whole.
  const learn::RescueResult a = learn::search_rescue(fw::derive_seed(1, 6229), o);
  const learn::RescueResult b = learn::search_rescue(fw::derive_seed(1, 6229), o);
  CHECK(a.sequences == b.sequences);
  CHECK(a.landed == b.landed);
  CHECK(a.sequences == 25 + 300);

  learn::RescueOptions bad;
  bad.grid_levels = 1;
  CHECK_THROWS_WITH(learn::validate(bad), Catch::Contains("grid levels"));
  bad = {};
  bad.grid_depth = learn::kMaxRescueGridDepth + 1;
  CHECK_THROWS_WITH(learn::validate(bad), Catch::Contains("grid depth"));
  bad = {};
  bad.horizon = 0;
  CHECK_THROWS_WITH(learn::validate(bad), Catch::Contains("horizon"));
  CHECK_THROWS_AS(learn::search_rescue(1, bad), std::invalid_argument);
}
