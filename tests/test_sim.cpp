// host_sim: the rigid body, contact, friction and impact stress against SPEC 1.4's reference values.
#include <catch2/catch.hpp>
#include <algorithm>
#include <bit>
#include <cmath>
#include <vector>

#include "lander/fw/fnv.hpp"
#include "lander/fw/rng.hpp"
#include "lander/sim/drop.hpp"
#include "lander/sim/host_math.hpp"
#include "lander/sim/lander.hpp"

using namespace lander::sim;
using namespace lander::sim::constants;
using Catch::Matchers::WithinAbs;

namespace {
double energy(const Lander& l) {
  return 0.5 * kMass * l.velocity().squaredNorm() + 0.5 * kInertia * l.omega() * l.omega() +
         kMass * kGravity * l.position().y();
}
}  // namespace

TEST_CASE("constants and colliders follow SPEC 1.1-1.2") {
  CHECK(kThrustMax == 4.081113406545613);
  CHECK(kRcsMax == 0.16056757359680382);
  CHECK_THAT(bounding_radius(), WithinAbs(5.292213, 1e-6));
  const double expected[8][2] = {{-4.044313, -2.882064}, {4.044313, -2.882064}, {-4.535000, -2.726967},
                                 {4.535000, -2.727874},  {-2.493343, 3.035204}, {-0.245797, 4.275980},
                                 {1.098377, 2.880107},   {2.261151, 1.174947}};
  for (int i = 0; i < kColliders; ++i) {
    CHECK_THAT(colliders()[static_cast<std::size_t>(i)].position.x(), WithinAbs(expected[i][0], 1e-6));
    CHECK_THAT(colliders()[static_cast<std::size_t>(i)].position.y(), WithinAbs(expected[i][1], 1e-6));
  }
  // Leg strength rows [cos d/s, sin d/s], [-sin d/h, cos d/h]; the cabin is the identity.
  const Mat2& left = colliders()[0].strength;
  CHECK_THAT(left(0, 0), WithinAbs(std::cos(M_PI / 6) / 3.0e4, 1e-15));
  CHECK_THAT(left(1, 0), WithinAbs(-std::sin(M_PI / 6) / 1.2e4, 1e-15));
  CHECK_THAT(colliders()[1].strength(0, 0), WithinAbs(std::cos(5 * M_PI / 6) / 3.0e4, 1e-15));
  CHECK(colliders()[5].strength == Mat2::Identity());
}

TEST_CASE("a lander initialised on the ground is raised to its resting height") {
  CHECK_THAT(rest_height(0.0), WithinAbs(2.882064, 1e-6));
  Lander l;
  l.initialise(Pose{0.3, 0.0, 0, 0, 0, 0});
  // The raise, then one step: the resting lander barely moves (it creeps by a few mm/s).
  CHECK(std::abs(l.position().y() - 2.882064) < 0.001);
  CHECK(!l.crashed());
  // Tilted: the lowest collider touches y = 0 exactly after the raise.
  const double theta = 0.4;
  double lowest = 1e9;
  for (const Collider& c : colliders()) {
    lowest = std::min(lowest, rest_height(theta) + std::sin(theta) * c.position.x() + std::cos(theta) * c.position.y());
  }
  CHECK_THAT(lowest, WithinAbs(0.0, 1e-12));
}

TEST_CASE("level touchdown: peak impact is 0.3569 per m/s of vertical speed") {
  const DropResult soft = drop_test(2.5);
  CHECK_THAT(soft.peak_impact, WithinAbs(0.8924, 5e-5));
  CHECK(!soft.crashed);
  CHECK(soft.landed);
  const DropResult hard = drop_test(3.0);
  CHECK_THAT(hard.peak_impact, WithinAbs(1.0708, 5e-5));
  CHECK(hard.crashed);
  for (double v : {1.0, 2.0, 3.5, 4.0, 5.0}) CHECK_THAT(drop_test(v).peak_impact / v, WithinAbs(0.3569, 5e-5));
  // The crash threshold is about 2.80 m/s.
  CHECK(!drop_test(2.79).crashed);
  CHECK(drop_test(2.81).crashed);
  CHECK(drop_test(2.5, 0, 0, Variant::strict).landed);
  CHECK(!drop_test(3.0, 0, 0, Variant::strict).landed);  // strict: a crashed lander never lands
}

TEST_CASE("free-falling touchdown: the impact scales with vy at the start of the touching step") {
  Lander l;
  l.initialise(Pose{0.0, 6.0, 0, 0, 0, 0});
  double vy_before = 0.0;
  while (!l.collided(kLeftFoot) && !l.contacted(kLeftFoot)) {
    vy_before = l.velocity().y();
    l.step(0.0, 0.0);
  }
  CHECK_THAT(l.breakage() / std::abs(vy_before), WithinAbs(0.3569, 5e-5));
}

TEST_CASE("settling after a drop takes 7, 7, 8, 8, 9 sim steps (within one)") {
  const double speeds[] = {3.0, 3.25, 3.5, 3.75, 4.0};
  const int expected[] = {7, 7, 8, 8, 9};
  for (int i = 0; i < 5; ++i) {
    const int steps = drop_test(speeds[i]).settle_steps;
    INFO("speed " << speeds[i]);
    CHECK(std::abs(steps - expected[i]) <= 1);
  }
}

TEST_CASE("the portable math library flies SPEC 1.4's drops as libm does, with its own strut matrices") {
  struct Drop {
    double speed, theta, omega;
  };
  const Drop drops[] = {{1.0, 0, 0}, {2.5, 0, 0}, {2.8, 0, 0}, {3.0, 0, 0}, {4.0, 0, 0}, {2.0, 0.3, 0.1}, {1.5, -0.6, -0.2}};
  for (const Drop& d : drops) {
    INFO("speed " << d.speed << " theta " << d.theta << " omega " << d.omega);
    const DropResult libm = drop_test(d.speed, d.theta, d.omega);
    DropResult portable;
    {
      const ScopedMathLibrary scope(MathLibrary::portable);
      portable = drop_test(d.speed, d.theta, d.omega);
    }
    CHECK(portable.peak_impact == Approx(libm.peak_impact).epsilon(1e-12));
    CHECK(portable.rest_height == Approx(libm.rest_height).epsilon(1e-14));
    CHECK(portable.crashed == libm.crashed);
    CHECK(portable.landed == libm.landed);
    CHECK(portable.settle_steps == libm.settle_steps);
  }
  const std::array<Collider, kColliders> libm = colliders();
  const ScopedMathLibrary scope(MathLibrary::portable);
  for (int i = 0; i < kColliders; ++i) {
    const Collider& p = colliders()[static_cast<std::size_t>(i)];
    CHECK(p.position == libm[static_cast<std::size_t>(i)].position);
    CHECK((p.strength - libm[static_cast<std::size_t>(i)].strength).cwiseAbs().maxCoeff() <= 1e-15 * p.strength.cwiseAbs().maxCoeff());
  }
}

TEST_CASE("with the portable math library the simulator computes the same bits on every machine") {
  // Tilted, spinning descents and touchdowns under random commands, every state bit digested.
  const ScopedMathLibrary scope(MathLibrary::portable);
  lander::fw::Rng rng(77);
  lander::fw::Fnv1a64 digest;
  const auto add = [&digest](double v) { digest.little_endian(std::bit_cast<std::uint64_t>(v), 8); };
  Lander l;
  for (int flight = 0; flight < 40; ++flight) {
    l.initialise({rng.uniform(-20, 20), rng.uniform(0, 8), rng.uniform(-2, 2), rng.uniform(-3, 0), rng.uniform(-0.8, 0.8),
                  rng.uniform(-0.3, 0.3)});
    for (int step = 0; step < 200; ++step) {
      const double thrust = rng.uniform(0, kThrustMax);  // one draw a statement: argument order is unspecified
      const double rcs = rng.uniform(-kRcsMax, kRcsMax);
      l.step(thrust, rcs);
      for (const double v : {l.position().x(), l.position().y(), l.velocity().x(), l.velocity().y(), l.theta(), l.omega(),
                             l.breakage()}) {
        add(v);
      }
    }
  }
  // Change it only with a change to the simulator or to fw::math that means to change it.
  CHECK(digest.h == 0x9f430116d206af1bULL);
}

TEST_CASE("free fall follows the discrete closed form") {
  Lander l;
  const double y0 = 100.0;
  l.initialise(Pose{0.0, y0, 0, 0, 0, 0});  // the initialisation runs step 1
  for (int n = 2; n <= 20; ++n) l.step(0.0, 0.0);
  const int n = 20;
  CHECK_THAT(y0 - l.position().y(), WithinAbs(kGravity * kDt * kDt * n * (n + 1) / 2, 1e-9));
  CHECK_THAT(y0 - l.position().y(), WithinAbs(0.8516, 5e-5));
  CHECK_THAT(l.velocity().y(), WithinAbs(-kGravity * kDt * n, 1e-12));
}

TEST_CASE("thrust g / cos(theta) at constant theta holds altitude") {
  for (double theta : {0.0, 0.2, -0.5}) {
    Lander l;
    l.initialise(Pose{0.0, 50.0, 0, 0, theta, 0});
    // After the zero-thrust initialisation step vy = -g dt; hover from there.
    const double y1 = l.position().y();
    const double vy1 = l.velocity().y();
    for (int i = 0; i < 200; ++i) l.step(kGravity / std::cos(theta), 0.0);
    CHECK_THAT(l.velocity().y(), WithinAbs(vy1, 1e-12));
    CHECK_THAT(l.position().y(), WithinAbs(y1 + 200 * kDt * vy1, 1e-9));
    CHECK_THAT(l.theta(), WithinAbs(theta, 0.0));
    // The horizontal component accelerates it sideways: -thrust sin(theta).
    CHECK_THAT(l.velocity().x(), WithinAbs(-200 * kDt * kGravity * std::tan(theta), 1e-9));
  }
}

TEST_CASE("RCS alone rotates the lander in place") {
  Lander l;
  l.initialise(Pose{5.0, 50.0, 0, 0, 0, 0});
  const double rcs = 0.1;
  for (int n = 1; n <= 20; ++n) l.step(0.0, rcs);
  CHECK_THAT(l.omega(), WithinAbs(rcs * kDt * 20, 1e-14));
  CHECK_THAT(l.theta(), WithinAbs(rcs * kDt * kDt * 20 * 21 / 2, 1e-14));
  CHECK(l.position().x() == 5.0);
  CHECK(l.velocity().x() == 0.0);
  // Commands beyond the limits are clipped.
  l.step(1e9, -1e9);
  CHECK(l.applied_thrust() == kThrustMax);
  CHECK(l.applied_rcs() == -kRcsMax);
}

TEST_CASE("a sideways touchdown sticks when slow and slides when fast") {
  auto after_touchdown = [](double vx) {
    Lander l;
    l.initialise(Pose{0.0, 0.0, vx, -0.5, 0, 0});  // impact in the initialisation step
    for (int i = 0; i < 3; ++i) l.step(0.0, 0.0);
    return l.velocity().x();
  };
  CHECK(std::abs(after_touchdown(0.2)) < 0.01);  // static friction stops it
  const double fast = after_touchdown(4.0);
  CHECK(fast > 2.0);  // kinetic friction only slows it
  CHECK(fast < 4.0);
}

TEST_CASE("contact never adds energy") {
  // Level drops: every impact step loses energy, and the lander never regains it.
  for (double v : {0.5, 1.0, 2.0, 3.0}) {
    Lander l;
    l.initialise(Pose{0.0, 4.0, 0.0, -v, 0.0, 0.0});
    double before_touch = -1.0, e = energy(l);
    for (int i = 0; i < 60; ++i) {
      const double prev = e;
      l.step(0.0, 0.0);
      e = energy(l);
      if (before_touch < 0 && l.collided(kLeftFoot)) {
        before_touch = prev;
        CHECK(e < prev);
      }
      if (before_touch > 0) CHECK(e < before_touch);
    }
    CHECK(before_touch > 0);
  }
  // Random touchdowns with tilt, spin and sideways speed. The discrete energy of semi-implicit
  // Euler with impulses at a predicted pose is not exactly monotone (an impulse's work and gravity's
  // land in different steps): measured over 3,000 such touchdowns its excess stays below 0.4 % of
  // the energy at the first touch, so 0.5 % bounds "no gain"; and touchdowns dissipate a lot.
  lander::fw::Rng rng(7);
  std::vector<double> kept;
  for (int trial = 0; trial < 300; ++trial) {
    Lander l;
    const Pose p{0.0, rng.uniform(3.0, 6.0), rng.uniform(-3.0, 3.0), rng.uniform(-4.0, -0.5),
                 rng.uniform(-0.6, 0.6), rng.uniform(-0.5, 0.5)};
    l.initialise(p);
    double at_first_touch = -1.0;
    for (int i = 0; i < 80; ++i) {
      const double before = energy(l);
      l.step(0.0, 0.0);
      bool touched = false;
      for (int c = 0; c < kColliders; ++c) touched = touched || l.collided(c) || l.contacted(c);
      if (touched && at_first_touch < 0) at_first_touch = before;
      if (at_first_touch > 0) {
        INFO("trial " << trial << " step " << i);
        CHECK(energy(l) <= at_first_touch * 1.005);
      }
    }
    REQUIRE(at_first_touch > 0);
    kept.push_back(energy(l) / at_first_touch);
  }
  std::sort(kept.begin(), kept.end());
  CHECK(kept[kept.size() / 2] < 0.9);
}

TEST_CASE("a touch on the cabin is a crash") {
  Lander l;
  l.initialise(Pose{0.0, 0.0, 0, -0.3, M_PI, 0});  // upside down: the cabin is lowest
  CHECK(l.collided(5));
  CHECK(l.crashed());
}

namespace {
// SPEC 1.3 transcribed directly (one sim step from a given state), to check the simulator's step
// rule by rule: the predicted poses of both passes, the lever arm at the start-of-step rotation, the
// iteration counts and restitution schedule, Gauss-Seidel application, flags and body-frame impulses.
struct RefBody {
  Vec2 x, v;
  double theta = 0, omega = 0;
  std::array<Vec2, kColliders> impulse;
  std::array<bool, kColliders> collided{}, contacted{};
  double breakage = 0;
};

bool ref_impulses(RefBody& b, double e, const Vec2& xp, double thp, double s0, double c0, bool collision) {
  if (xp.y() > bounding_radius()) return false;
  const double ps = std::sin(thp), pc = std::cos(thp);
  std::array<double, kColliders> h;
  std::vector<int> order;
  for (int i = 0; i < kColliders; ++i) {
    const Vec2& p = colliders()[static_cast<std::size_t>(i)].position;
    h[static_cast<std::size_t>(i)] = xp.y() + ps * p.x() + pc * p.y();
    order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int c) { return h[static_cast<std::size_t>(a)] < h[static_cast<std::size_t>(c)]; });
  bool processed = false;
  for (int i : order) {
    if (h[static_cast<std::size_t>(i)] > 0.0) break;
    const Vec2& p = colliders()[static_cast<std::size_t>(i)].position;
    const Vec2 u = b.v + b.omega * Vec2(-s0 * p.x() - c0 * p.y(), c0 * p.x() - s0 * p.y());
    if (u.y() > 0.0) continue;
    const Vec2 r(pc * p.x() - ps * p.y(), ps * p.x() + pc * p.y());
    const Vec2 t(r.y(), -r.x());
    const Mat2 k = Mat2::Identity() / kMass + (t * t.transpose()) / kInertia;
    const double bx = -u.x(), by = -(1.0 + e) * u.y(), det = k(0, 0) * k(1, 1) - k(0, 1) * k(1, 0);
    Vec2 j((k(1, 1) * bx - k(0, 1) * by) / det, (k(0, 0) * by - k(1, 0) * bx) / det);  // K J = b
    if (std::abs(j.x()) > kStaticFriction * j.y()) {
      const double f = u.x() > 0.0 ? -kKineticFriction : kKineticFriction;
      const double jy = -(1.0 + e) * u.y() / (f * k(1, 0) + k(1, 1));
      j = Vec2(f * jy, jy);
    }
    b.v += j / kMass;
    b.omega += (r.x() * j.y() - r.y() * j.x()) / kInertia;
    (collision ? b.collided : b.contacted)[static_cast<std::size_t>(i)] = true;
    b.impulse[static_cast<std::size_t>(i)] += Vec2(pc * j.x() + ps * j.y(), -ps * j.x() + pc * j.y());
    processed = true;
  }
  return processed;
}

RefBody ref_step(const Pose& s, double thrust, double rcs) {
  RefBody b;
  b.x = Vec2(s.x, s.y);
  b.v = Vec2(s.vx, s.vy);
  b.theta = s.theta;
  b.omega = s.omega;
  b.impulse.fill(Vec2::Zero());
  const double s0 = std::sin(s.theta), c0 = std::cos(s.theta);
  const Vec2 dv = Vec2(-thrust * s0, thrust * c0 - kGravity) * kDt;
  const double dw = rcs * kDt;
  for (int it = 0; it < 5; ++it) {
    if (!ref_impulses(b, 0.2, b.x + kDt * (b.v + dv), b.theta + kDt * (b.omega + dw), s0, c0, true)) break;
  }
  b.v += dv;
  b.omega += dw;
  for (int k = 0; k < 10; ++k) {
    if (!ref_impulses(b, (k - 9) / 10.0, b.x + kDt * b.v, b.theta + kDt * b.omega, s0, c0, false)) break;
  }
  b.x += kDt * b.v;
  b.theta += kDt * b.omega;
  for (int i = 0; i < kColliders; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    b.breakage = std::max(b.breakage, (colliders()[ui].strength * b.impulse[ui]).norm());
  }
  return b;
}
}  // namespace

TEST_CASE("each sim step of tilted, spinning touchdowns agrees with SPEC 1.3 transcribed") {
  lander::fw::Rng rng(31);
  int compared_contacts = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Lander l;
    const Pose p{rng.uniform(-5.0, 5.0), rng.uniform(3.0, 6.0), rng.uniform(-3.0, 3.0), rng.uniform(-4.0, -0.5),
                 rng.uniform(-0.6, 0.6), rng.uniform(-1.0, 1.0)};
    l.initialise(p);
    for (int i = 0; i < 40; ++i) {
      const Pose before = l.pose();
      const double thrust = rng.uniform(0.0, 0.8 * kGravity), rcs = rng.uniform(-kRcsMax, kRcsMax);
      const double b0 = l.breakage();
      l.step(thrust, rcs);
      const RefBody ref = ref_step(before, thrust, rcs);
      INFO("trial " << trial << " step " << i);
      REQUIRE_THAT(l.velocity().x(), WithinAbs(ref.v.x(), 1e-9));
      REQUIRE_THAT(l.velocity().y(), WithinAbs(ref.v.y(), 1e-9));
      REQUIRE_THAT(l.omega(), WithinAbs(ref.omega, 1e-9));
      REQUIRE_THAT(l.position().x(), WithinAbs(ref.x.x(), 1e-9));
      REQUIRE_THAT(l.position().y(), WithinAbs(ref.x.y(), 1e-9));
      REQUIRE_THAT(l.theta(), WithinAbs(ref.theta, 1e-9));
      bool any = false;
      for (int c = 0; c < kColliders; ++c) {
        REQUIRE(l.collided(c) == ref.collided[static_cast<std::size_t>(c)]);
        REQUIRE(l.contacted(c) == ref.contacted[static_cast<std::size_t>(c)]);
        REQUIRE_THAT(l.impulse(c).x(), WithinAbs(ref.impulse[static_cast<std::size_t>(c)].x(), 1e-6));
        REQUIRE_THAT(l.impulse(c).y(), WithinAbs(ref.impulse[static_cast<std::size_t>(c)].y(), 1e-6));
        any = any || ref.collided[static_cast<std::size_t>(c)] || ref.contacted[static_cast<std::size_t>(c)];
      }
      REQUIRE_THAT(l.breakage(), WithinAbs(std::max(b0, ref.breakage), 1e-12));
      compared_contacts += any;
    }
  }
  CHECK(compared_contacts > 1500);
}

TEST_CASE("a touchdown's flags: the collision pass sets 'collided', the contact pass 'contacted'") {
  // A level 2.5 m/s touchdown in the initialisation step: the collision pass (restitution 0.2)
  // leaves the feet separating, so the contact pass processes nothing in that step.
  Lander l;
  l.initialise(Pose{0.0, 0.0, 0.0, -2.5, 0.0, 0.0});
  CHECK(l.collided(kLeftFoot));
  CHECK(l.collided(kRightFoot));
  CHECK(!l.contacted(kLeftFoot));
  CHECK(!l.contacted(kRightFoot));
  for (int c = 2; c < kColliders; ++c) CHECK(!l.collided(c));
}

TEST_CASE("flags and impulses are cleared every step: none remain once the lander lifts off") {
  Lander l;
  l.initialise(Pose{0.0, 0.0, 0.0, -1.0, 0.0, 0.0});
  for (int i = 0; i < 10; ++i) l.step(0.0, 0.0);
  REQUIRE(l.feet_in_contact());
  for (int i = 0; i < 20; ++i) l.step(kThrustMax, 0.0);  // 4.08 > g: it climbs away
  REQUIRE(l.position().y() > rest_height(0.0) + 0.5);
  for (int c = 0; c < kColliders; ++c) {
    CHECK(!l.collided(c));
    CHECK(!l.contacted(c));
    CHECK(l.impulse(c) == Vec2::Zero());
  }
}

TEST_CASE("a collider at rest on the ground (u_y = 0) is processed, not skipped as separating") {
  // Initialised at rest on the ground: in the collision pass the predicted pose (with this step's
  // gravity) is below ground while the contact-point velocity is exactly 0, so the feet are processed
  // (with a zero impulse) and flagged.
  Lander l;
  l.initialise(Pose{0.3, 0.0, 0.0, 0.0, 0.0, 0.0});
  CHECK(l.collided(kLeftFoot));
  CHECK(l.collided(kRightFoot));
}

TEST_CASE("initialise() resets the breakage and the crash latch of a reused lander") {
  Lander l;
  l.initialise(Pose{0.0, 0.0, 0, -0.3, M_PI, 0});  // upside down: a crash
  REQUIRE(l.crashed());
  REQUIRE(l.breakage() > 1.0);
  l.initialise(Pose{0.0, 50.0, 0, 0, 0, 0});  // in free flight: nothing touches
  CHECK(!l.crashed());
  CHECK(l.breakage() == 0.0);
}

TEST_CASE("every collider's strength matrix follows SPEC 1.2: legs 0-3 by side, cabin 4-7 the identity") {
  for (int i = 0; i < kColliders; ++i) {
    const Mat2& s = colliders()[static_cast<std::size_t>(i)].strength;
    INFO("collider " << i);
    if (i < 4) {
      const double d = i % 2 == 0 ? M_PI / 6 : 5 * M_PI / 6;  // left points 0, 2; right points 1, 3
      CHECK_THAT(s(0, 0), WithinAbs(std::cos(d) / 3.0e4, 1e-15));
      CHECK_THAT(s(0, 1), WithinAbs(std::sin(d) / 3.0e4, 1e-15));
      CHECK_THAT(s(1, 0), WithinAbs(-std::sin(d) / 1.2e4, 1e-15));
      CHECK_THAT(s(1, 1), WithinAbs(std::cos(d) / 1.2e4, 1e-15));
    } else {
      CHECK(s == Mat2::Identity());
    }
  }
}

TEST_CASE("a negative thrust command is clipped to 0, not applied downward") {
  Lander l;
  l.initialise(Pose{0.0, 50.0, 0, 0, 0, 0});
  const double vy = l.velocity().y();
  l.step(-3.0, 0.0);
  CHECK(l.applied_thrust() == 0.0);
  CHECK_THAT(l.velocity().y(), WithinAbs(vy - kGravity * kDt, 1e-15));
}
