// host_sim: the episode of SPEC 2 (timing, mirroring, termination, reward, timeout, initial states).
#include <catch2/catch.hpp>
#include <cmath>
#include <stdexcept>

#include "lander/sim/episode.hpp"

using namespace lander::sim;
using namespace lander::sim::constants;
using Catch::Matchers::WithinAbs;

TEST_CASE("variants parse and print") {
  CHECK(parse_variant("original") == Variant::original);
  CHECK(parse_variant("strict") == Variant::strict);
  CHECK(!parse_variant("loose"));
  CHECK(to_string(Variant::strict) == "strict");
}

TEST_CASE("a decision is ten sim steps with the action held") {
  Episode a(Variant::original, Frame::world);
  a.reset(Pose{3.0, 15.0, 0.5, -1.0, 0.1, 0.02});
  Lander b;
  b.initialise(Pose{3.0, 15.0, 0.5, -1.0, 0.1, 0.02});
  const StepResult r = a.step(Action{3.0, -0.05});
  for (int i = 0; i < 10; ++i) b.step(3.0, -0.05);
  CHECK(a.lander().pose().x == b.pose().x);
  CHECK(a.lander().pose().vy == b.pose().vy);
  CHECK(a.lander().pose().omega == b.pose().omega);
  CHECK(r.info.thrust_used == 3.0);
  CHECK_THAT(r.reward, WithinAbs(-0.01 * 3.0 / kThrustMax, 1e-15));
  CHECK(!r.done());
  CHECK(a.decisions() == 1);
}

TEST_CASE("the 20 Hz hold/tick interface equals step()") {
  Episode a, b;
  a.reset(42);
  b.reset(42);
  for (int d = 0; d < 30 && !a.done(); ++d) {
    const Action act{2.0 + 0.05 * d, 0.01 * ((d % 5) - 2)};
    const StepResult ra = a.step(act);
    b.hold(act);
    std::optional<StepResult> rb;
    for (int t = 0; t < kStepsPerDecision; ++t) {
      CHECK(!rb);
      rb = b.tick();
    }
    REQUIRE(rb);
    CHECK(ra.reward == rb->reward);
    CHECK(ra.observation == rb->observation);
    CHECK(ra.terminated == rb->terminated);
  }
}

TEST_CASE("actions: non-finite ones are rejected, out-of-range ones clipped") {
  Episode ep;
  ep.reset(1);
  CHECK_THROWS_AS(ep.step(Action{NAN, 0.0}), std::invalid_argument);
  CHECK_THROWS_AS(ep.step(Action{1.0, INFINITY}), std::invalid_argument);
  const StepResult r = ep.step(Action{1e9, 0.0});
  CHECK(r.info.thrust_used == kThrustMax);
  CHECK_THAT(r.reward, WithinAbs(-0.01, 1e-15));
  CHECK(ep.decisions() == 1);  // the rejected actions changed nothing
}

TEST_CASE("landing: +1 minus the distance, and the variants' impact rule") {
  // Resting on the ground one lander width from the target, engines off.
  for (Variant v : {Variant::original, Variant::strict}) {
    Episode ep(v, Frame::world);
    ep.reset(Pose{kWidth, 0.0, 0, 0, 0, 0});
    const StepResult r = ep.step(Action{0.0, 0.0});
    REQUIRE(r.terminated);
    CHECK(r.info.landed);
    CHECK(ep.outcome() == Outcome::landed);
    const double penalty = std::log10(1.0 + r.info.impact);
    CHECK(r.info.impact > 0.0);  // settling on the ground takes small impulses
    if (v == Variant::original) {
      CHECK_THAT(r.reward, WithinAbs(1.0 - std::abs(r.info.x) / kWidth, 1e-12));
    } else {
      CHECK_THAT(r.reward, WithinAbs(1.0 - std::abs(r.info.x) / kWidth - penalty, 1e-12));
    }
    CHECK_THROWS_AS(ep.step(Action{}), std::logic_error);
  }
}

TEST_CASE("a hard landing that settles: original counts a landing, strict a crash") {
  for (Variant v : {Variant::original, Variant::strict}) {
    Episode ep(v, Frame::world);
    ep.reset(Pose{2.0, 0.0, 0.0, -3.2, 0.0, 0.0});  // crashes in the initialisation step, then settles
    REQUIRE(ep.lander().crashed());
    const StepResult r = ep.step(Action{0.0, 0.0});
    REQUIRE(r.terminated);
    if (v == Variant::original) {
      CHECK(r.info.landed);
      CHECK(!r.info.crashed);
      CHECK_THAT(r.reward, WithinAbs(1.0 - std::abs(r.info.x) / kWidth, 1e-12));  // no impact penalty
    } else {
      CHECK(!r.info.landed);
      CHECK(r.info.crashed);
      CHECK(r.info.impact > 1.0);
      CHECK_THAT(r.reward, WithinAbs(-std::abs(r.info.x) / kWidth - std::log10(1.0 + r.info.impact), 1e-12));
    }
  }
}

TEST_CASE("flying beyond |x| = 100 m is a crash at the decision") {
  Episode ep(Variant::original, Frame::world);
  ep.reset(Pose{99.0, 30.0, 5.0, 0.0, 0.0, 0.0});
  const StepResult r = ep.step(Action{kGravity, 0.0});
  REQUIRE(r.terminated);
  CHECK(r.info.crashed);
  CHECK(r.info.x > 100.0);
  CHECK_THAT(r.reward, WithinAbs(-0.01 * kGravity / kThrustMax - r.info.x / kWidth, 1e-12));
}

TEST_CASE("after 1,200 decisions the timeout update gives exactly -1 on the same state") {
  Episode ep(Variant::original, Frame::world);
  ep.reset(Pose{0.0, 500.0, 0.0, 0.0, 0.0, 0.0});
  double ret = 0.0;
  for (int d = 0; d < kMaxDecisions; ++d) {
    const StepResult r = ep.step(Action{kGravity, 0.0});
    REQUIRE(!r.done());
    ret += r.reward;
  }
  REQUIRE(ep.awaiting_timeout());
  const Observation before = ep.observation();
  CHECK_THROWS_AS(ep.tick(), std::logic_error);
  const StepResult t = ep.step(Action{1.0, 0.0});
  CHECK(t.truncated);
  CHECK(!t.terminated);
  CHECK(t.reward == -1.0);
  CHECK(t.observation == before);
  CHECK(ep.outcome() == Outcome::timeout);
  ret += t.reward;
  CHECK_THAT(ret, WithinAbs(-1.0 + kMaxDecisions * (-0.01 * kGravity / kThrustMax), 1e-9));
  CHECK_THROWS_AS(ep.step(Action{}), std::logic_error);
}

TEST_CASE("mirroring: the agent sees x >= 0 and its RCS is negated back") {
  const Pose left{-12.0, 14.0, 0.7, -0.4, 0.3, -0.05};
  Episode agent(Variant::original, Frame::agent);
  Episode world(Variant::original, Frame::world);
  const Observation seen = agent.reset(left);
  world.reset(left);
  CHECK(seen[0] == -agent.lander().position().x());
  CHECK(seen[2] == -agent.lander().velocity().x());
  CHECK(seen[4] == -agent.lander().theta());
  CHECK(seen[5] == -agent.lander().omega());
  CHECK(seen[3] == agent.lander().velocity().y());
  for (int d = 0; d < 8; ++d) {
    agent.step(Action{2.0, 0.08});
    world.step(Action{2.0, -0.08});
    CHECK(agent.lander().pose().x == world.lander().pose().x);
    CHECK(agent.lander().pose().theta == world.lander().pose().theta);
  }
}

TEST_CASE("a mirrored start with mirrored RCS flies the mirrored trajectory") {
  const Pose p{7.3, 12.0, -0.4, -1.1, 0.21, -0.03};
  const Pose m{-7.3, 12.0, 0.4, -1.1, -0.21, 0.03};
  Episode a(Variant::original, Frame::world), b(Variant::original, Frame::world);
  a.reset(p);
  b.reset(m);
  bool touched = false;
  for (int d = 0; d < 40 && !a.done() && !b.done(); ++d) {
    const double rcs = 0.02 * std::sin(0.7 * d);
    a.hold(Action{1.2, rcs});
    b.hold(Action{1.2, -rcs});
    for (int t = 0; t < kStepsPerDecision; ++t) {
      a.tick();
      b.tick();
      for (int c = 0; c < kColliders; ++c) touched = touched || a.lander().contacted(c) || a.lander().collided(c);
      const Pose pa = a.lander().pose(), pb = b.lander().pose();
      if (!touched) {  // in flight: exact
        REQUIRE(pa.x == -pb.x);
        REQUIRE(pa.y == pb.y);
        REQUIRE(pa.vx == -pb.vx);
        REQUIRE(pa.vy == pb.vy);
        REQUIRE(pa.theta == -pb.theta);
        REQUIRE(pa.omega == -pb.omega);
      } else {  // after contact: close (the outer legs differ by 0.9 mm; ties go to foot 0)
        CHECK_THAT(pa.x, WithinAbs(-pb.x, 0.05));
        CHECK_THAT(pa.y, WithinAbs(pb.y, 0.05));
      }
    }
  }
  CHECK(touched);
}

TEST_CASE("initial states follow SPEC 2") {
  lander::fw::Rng rng(2024);
  const int n = 40000;
  double sum_abs_x = 0, sum_theta2 = 0, sum_y = 0;
  int negative = 0, on_ground = 0;
  double max_abs_x = 0, max_y = 0;
  for (int i = 0; i < n; ++i) {
    const Pose p = Episode::initial_pose(rng);
    sum_abs_x += std::abs(p.x);
    max_abs_x = std::max(max_abs_x, std::abs(p.x));
    negative += p.x < 0;
    sum_y += p.y;
    max_y = std::max(max_y, p.y);
    sum_theta2 += p.theta * p.theta;
    on_ground += p.y < rest_height(p.theta);
    CHECK((p.vx == 0 && p.vy == 0 && p.omega == 0));
  }
  CHECK_THAT(sum_abs_x / n, WithinAbs(15.0, 0.15));
  CHECK(max_abs_x < 30.0);
  CHECK_THAT(negative / double(n), WithinAbs(0.5, 0.01));
  CHECK_THAT(sum_y / n, WithinAbs(10.0, 0.1));
  CHECK(max_y < 20.0);
  CHECK_THAT(std::sqrt(sum_theta2 / n), WithinAbs(M_PI / 8, 0.005));
  CHECK_THAT(on_ground / double(n), WithinAbs(0.20, 0.02));  // "about 20 %"
}

TEST_CASE("the same seed gives the same episode") {
  Episode a, b;
  CHECK(a.reset(99) == b.reset(99));
  Episode c;
  CHECK(c.reset(100) != a.observation());
}

TEST_CASE("the RCS sign fixed at a decision is held even when x changes sign during the interval") {
  // Starts just left of x = 0 moving right: x crosses 0 within the first interval.
  const Pose p{-0.2, 15.0, 1.0, 0.0, 0.05, 0.01};
  Episode agent(Variant::original, Frame::agent), world(Variant::original, Frame::world);
  const Observation seen = agent.reset(p);
  world.reset(p);
  CHECK(seen[0] > 0.0);  // mirrored
  bool crossed = false;
  for (int d = 0; d < 3; ++d) {
    const double sign = world.lander().position().x() < 0.0 ? -1.0 : 1.0;
    agent.hold(Action{2.0, 0.1});
    world.hold(Action{2.0, sign * 0.1});
    for (int t = 0; t < kStepsPerDecision; ++t) {
      agent.tick();
      world.tick();
      crossed = crossed || (d == 0 && agent.lander().position().x() > 0.0 && t < kStepsPerDecision - 1);
      REQUIRE(agent.lander().applied_rcs() == world.lander().applied_rcs());
      REQUIRE(agent.lander().pose().theta == world.lander().pose().theta);
    }
  }
  CHECK(crossed);
}

TEST_CASE("mirroring is for x < 0 strictly: at x = 0 exactly nothing is negated") {
  // vx = 0, theta = 0 and no thrust keep x at exactly 0 through the initialisation step and the
  // first interval, while omega turns the lander.
  Episode ep(Variant::original, Frame::agent);
  const Observation seen = ep.reset(Pose{0.0, 15.0, 0.0, 0.0, 0.0, 0.3});
  REQUIRE(ep.lander().position().x() == 0.0);
  CHECK(seen[0] == 0.0);
  CHECK(!std::signbit(seen[0]));
  CHECK(seen[4] == ep.lander().theta());  // not -theta
  CHECK(seen[4] > 0.0);
  CHECK(seen[5] == 0.3);
  ep.hold(Action{0.0, 0.1});
  ep.tick();
  CHECK(ep.lander().applied_rcs() == 0.1);  // the RCS command is not negated either
}

TEST_CASE("the out-of-bounds test is |x| > 100 m: on both sides, and strictly greater") {
  SECTION("exactly 100 m is not out of bounds") {
    for (double x : {100.0, -100.0}) {
      Episode ep(Variant::original, Frame::world);
      ep.reset(Pose{x, 50.0, 0.0, 0.0, 0.0, 0.0});  // vx = 0, theta = 0: x stays exactly at +-100
      const StepResult r = ep.step(Action{kGravity, 0.0});
      REQUIRE(r.info.x == x);
      CHECK(!r.done());
      CHECK(!ep.lander().crashed());
    }
  }
  SECTION("beyond -100 m is a crash, charged |x| / W") {
    Episode ep(Variant::original, Frame::world);
    ep.reset(Pose{-99.0, 30.0, -5.0, 0.0, 0.0, 0.0});
    const StepResult r = ep.step(Action{kGravity, 0.0});
    REQUIRE(r.terminated);
    CHECK(r.info.crashed);
    CHECK(r.info.x < -100.0);
    CHECK_THAT(r.reward, WithinAbs(-0.01 * kGravity / kThrustMax + r.info.x / kWidth, 1e-12));
  }
}

TEST_CASE("landed needs the speed |v| < 0.1, horizontal included: a sliding lander has not landed") {
  // On the ground, both feet in contact, sliding sideways at 1.5 m/s: kinetic friction (0.9 g) slows
  // it, but after 0.5 s it still slides at well over 0.1 m/s while |vy| is tiny.
  for (Variant v : {Variant::original, Variant::strict}) {
    Episode ep(v, Frame::world);
    ep.reset(Pose{0.0, 0.0, 1.5, 0.0, 0.0, 0.0});
    const StepResult r = ep.step(Action{0.0, 0.0});
    REQUIRE(ep.lander().feet_in_contact());
    REQUIRE(std::abs(ep.lander().velocity().y()) < kLandedSpeed);
    REQUIRE(ep.lander().velocity().x() > 0.2);
    CHECK(!r.terminated);
    CHECK(!r.info.landed);
    // It stops within the next two intervals and then lands.
    StepResult r2 = ep.step(Action{0.0, 0.0});
    if (!r2.done()) r2 = ep.step(Action{0.0, 0.0});
    CHECK(r2.info.landed);
  }
}

TEST_CASE("a landing left of the target is charged |x| / W too") {
  for (Variant v : {Variant::original, Variant::strict}) {
    Episode ep(v, Frame::world);
    ep.reset(Pose{-2.0 * kWidth, 0.0, 0, 0, 0.0, 0});
    const StepResult r = ep.step(Action{0.0, 0.0});
    REQUIRE(r.info.landed);
    REQUIRE(r.info.x < 0.0);
    const double impact = v == Variant::strict ? std::log10(1.0 + r.info.impact) : 0.0;
    CHECK_THAT(r.reward, WithinAbs(1.0 - std::abs(r.info.x) / kWidth - impact, 1e-12));
    CHECK(r.reward < -0.9);
  }
}

TEST_CASE("the impact penalty: the initialisation step counts toward decision 1, and breakage resets at each decision") {
  // A 1.5 m/s touchdown in the initialisation step, sliding at 3 m/s so it has not landed at
  // decision 1 (the impact's friction and then kinetic friction slow it); decision 2 only sees the
  // small impulses of sliding on.
  Episode ep(Variant::strict, Frame::world);
  ep.reset(Pose{0.0, 0.0, 3.0, -1.5, 0.0, 0.0});
  const double at_initialisation = ep.lander().breakage();
  REQUIRE(at_initialisation > 0.5);
  const StepResult r1 = ep.step(Action{0.0, 0.0});
  REQUIRE(!r1.done());
  CHECK(r1.info.impact == at_initialisation);  // the peak was the initialisation step's
  CHECK_THAT(r1.reward, WithinAbs(-std::log10(1.0 + r1.info.impact), 1e-12));
  CHECK(ep.lander().breakage() == 0.0);  // reset after being charged
  const StepResult r2 = ep.step(Action{0.0, 0.0});
  CHECK(r2.info.impact < 0.1);
}

TEST_CASE("original: breakage is not reset on the landing decision") {
  Episode ep(Variant::original, Frame::world);
  ep.reset(Pose{3.0, 0.0, 0.0, -2.0, 0.0, 0.0});
  const StepResult r = ep.step(Action{0.0, 0.0});
  REQUIRE(r.info.landed);
  CHECK(r.info.impact > 0.5);
  CHECK(ep.lander().breakage() == r.info.impact);  // not charged, not reset
  Episode strict(Variant::strict, Frame::world);
  strict.reset(Pose{3.0, 0.0, 0.0, -2.0, 0.0, 0.0});
  REQUIRE(strict.step(Action{0.0, 0.0}).info.landed);
  CHECK(strict.lander().breakage() == 0.0);  // charged, then reset
}

TEST_CASE("a reused episode starts afresh: no crash, impact or hold carries over") {
  Episode ep(Variant::original, Frame::world);
  ep.reset(Pose{0.0, 0.0, 0.0, -2.0, 0.0, 0.0});  // an original-variant landing keeps its breakage
  REQUIRE(ep.step(Action{0.0, 0.0}).info.landed);
  REQUIRE(ep.lander().breakage() > 0.5);
  ep.reset(Pose{0.0, 50.0, 0.0, 0.0, 0.0, 0.0});
  const StepResult r = ep.step(Action{1.0, 0.0});
  CHECK(!r.done());
  CHECK(r.info.impact == 0.0);
  CHECK_THAT(r.reward, WithinAbs(-0.01 * 1.0 / kThrustMax, 1e-15));
  // The hold is cleared at each decision: a tick without hold() runs with no command.
  ep.tick();
  CHECK(ep.lander().applied_thrust() == 0.0);
  CHECK(ep.lander().applied_rcs() == 0.0);
  // A crash that then settles (an original-variant landing) leaves the latch set; reset clears it.
  Episode hard(Variant::original, Frame::world);
  hard.reset(Pose{2.0, 0.0, 0.0, -3.2, 0.0, 0.0});
  REQUIRE(hard.step(Action{0.0, 0.0}).info.landed);
  REQUIRE(hard.lander().crashed());
  hard.reset(Pose{0.0, 50.0, 0.0, 0.0, 0.0, 0.0});
  CHECK(!hard.lander().crashed());
  CHECK(!hard.step(Action{1.0, 0.0}).done());
}
