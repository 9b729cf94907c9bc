#include "lander/sim/lander.hpp"

#include <algorithm>
#include <cmath>

#include "lander/sim/host_math.hpp"

namespace lander::sim {
namespace {

using namespace constants;

// Image coordinates (u, v) of the colliders on a lander picture 9.07 m wide (SPEC 1.2).
constexpr double kImageUV[kColliders][2] = {
    {0.0541, 0.0456}, {0.9459, 0.0456}, {0.0000, 0.0627}, {1.0000, 0.0626},
    {0.2251, 0.6980}, {0.4729, 0.8348}, {0.6211, 0.6809}, {0.7493, 0.4929},
};
constexpr double kImageCentreY = 0.5508 + (4.7515 - 6.4516) / 9.07;
constexpr double kPi = 3.141592653589793238462643383279502884;

Mat2 leg_strength(double strut_direction) {
  const double c = host_math::cos(strut_direction);
  const double s = host_math::sin(strut_direction);
  Mat2 m;
  m << c / kAxialStrength, s / kAxialStrength, -s / kShearStrength, c / kShearStrength;
  return m;
}

std::array<Collider, kColliders> make_colliders() {
  std::array<Collider, kColliders> out;
  for (int i = 0; i < kColliders; ++i) {
    out[static_cast<std::size_t>(i)].position =
        Vec2((kImageUV[i][0] - 0.5) * kWidth, (kImageUV[i][1] - kImageCentreY) * kWidth);
  }
  // Feet and outer leg points: legs, strut at pi/6 on the left and 5 pi/6 on the right.
  for (int i = 0; i < 4; ++i) out[static_cast<std::size_t>(i)].strength = leg_strength(i % 2 == 0 ? kPi / 6 : 5 * kPi / 6);
  // Cabin points: any real impulse there is a crash.
  for (int i = 4; i < kColliders; ++i) out[static_cast<std::size_t>(i)].strength = Mat2::Identity();
  return out;
}

double clip(double v, double lo, double hi) { return std::min(std::max(v, lo), hi); }

}  // namespace

// One table per math library: the struts' strength matrices take the library's sin and cos.
const std::array<Collider, kColliders>& colliders() {
  if (host_math::portable()) {
    static const std::array<Collider, kColliders> portable_table = make_colliders();
    return portable_table;
  }
  static const std::array<Collider, kColliders> libm_table = make_colliders();
  return libm_table;
}

double bounding_radius() {  // the positions do not depend on the math library
  static const double radius = [] {
    double r = 0.0;
    for (const Collider& c : colliders()) r = std::max(r, c.position.norm());
    return r;
  }();
  return radius;
}

double rest_height(double theta) {
  const double s = host_math::sin(theta);
  const double c = host_math::cos(theta);
  double lowest = 0.0;
  bool first = true;
  for (const Collider& col : colliders()) {
    const double h = s * col.position.x() + c * col.position.y();
    lowest = first ? h : std::min(lowest, h);
    first = false;
  }
  return -lowest;
}

Lander::Lander() { impulse_.fill(Vec2::Zero()); }

void Lander::initialise(const Pose& pose) {
  position_ = Vec2(pose.x, std::max(pose.y, rest_height(pose.theta)));
  velocity_ = Vec2(pose.vx, pose.vy);
  theta_ = pose.theta;
  omega_ = pose.omega;
  breakage_ = 0.0;
  crashed_ = false;
  applied_thrust_ = 0.0;
  applied_rcs_ = 0.0;
  step(0.0, 0.0);
}

bool Lander::apply_impulses(double restitution, const Vec2& predicted_position, double predicted_theta,
                            const StepRotation& now, Pass pass) {
  if (predicted_position.y() > bounding_radius()) return false;
  const auto& cols = colliders();
  const double ps = host_math::sin(predicted_theta);
  const double pc = host_math::cos(predicted_theta);
  // Predicted world heights, visited lowest first (stable: ties keep the lower index first).
  std::array<double, kColliders> height;
  std::array<int, kColliders> order;
  for (int i = 0; i < kColliders; ++i) {
    const Vec2& p = cols[static_cast<std::size_t>(i)].position;
    height[static_cast<std::size_t>(i)] = predicted_position.y() + ps * p.x() + pc * p.y();
    order[static_cast<std::size_t>(i)] = i;
  }
  for (int i = 1; i < kColliders; ++i) {  // insertion sort: stable, no heap
    const int item = order[static_cast<std::size_t>(i)];
    int j = i - 1;
    while (j >= 0 && height[static_cast<std::size_t>(order[static_cast<std::size_t>(j)])] > height[static_cast<std::size_t>(item)]) {
      order[static_cast<std::size_t>(j + 1)] = order[static_cast<std::size_t>(j)];
      --j;
    }
    order[static_cast<std::size_t>(j + 1)] = item;
  }

  // Lever arms for the contact-point velocity use the start-of-step rotation.
  const double s = now.sin;
  const double c = now.cos;
  bool processed = false;
  for (int n = 0; n < kColliders; ++n) {
    const int i = order[static_cast<std::size_t>(n)];
    if (height[static_cast<std::size_t>(i)] > 0.0) break;
    const Vec2& p = cols[static_cast<std::size_t>(i)].position;
    const Vec2 u = velocity_ + omega_ * Vec2(-s * p.x() - c * p.y(), c * p.x() - s * p.y());
    if (u.y() > 0.0) continue;  // separating

    const Vec2 r(pc * p.x() - ps * p.y(), ps * p.x() + pc * p.y());
    const Vec2 t(r.y(), -r.x());
    const Mat2 k = Mat2::Identity() / kMass + (t * t.transpose()) / kInertia;
    const double rhs_x = -u.x();
    const double rhs_y = -(1.0 + restitution) * u.y();
    const double det = k(0, 0) * k(1, 1) - k(0, 1) * k(1, 0);
    Vec2 j((k(1, 1) * rhs_x - k(0, 1) * rhs_y) / det, (k(0, 0) * rhs_y - k(1, 0) * rhs_x) / det);
    if (std::abs(j.x()) > kStaticFriction * j.y()) {  // outside the friction cone: slide
      const double f = u.x() > 0.0 ? -kKineticFriction : kKineticFriction;
      const double jy = rhs_y / (f * k(1, 0) + k(1, 1));
      j = Vec2(f * jy, jy);
    }
    velocity_ += j / kMass;
    omega_ += (r.x() * j.y() - r.y() * j.x()) / kInertia;
    (pass == Pass::collision ? collided_ : contacted_)[static_cast<std::size_t>(i)] = true;
    // Accumulate in the body frame: R(theta')^T J.
    impulse_[static_cast<std::size_t>(i)] += Vec2(pc * j.x() + ps * j.y(), -ps * j.x() + pc * j.y());
    processed = true;
  }
  return processed;
}

void Lander::step(double thrust, double rcs) {
  applied_thrust_ = clip(thrust, 0.0, kThrustMax);
  applied_rcs_ = clip(rcs, -kRcsMax, kRcsMax);
  impulse_.fill(Vec2::Zero());
  collided_.fill(false);
  contacted_.fill(false);

  const StepRotation now{host_math::sin(theta_), host_math::cos(theta_)};  // theta is fixed until the step's end
  const Vec2 dv = Vec2(-applied_thrust_ * now.sin, applied_thrust_ * now.cos - kGravity) * kDt;
  const double dw = applied_rcs_ * kDt;

  // Collision pass: the predicted pose includes this step's forces; the impulses do not see them.
  for (int it = 0; it < kCollisionIterations; ++it) {
    const Vec2 predicted = position_ + kDt * (velocity_ + dv);
    const double predicted_theta = theta_ + kDt * (omega_ + dw);
    if (!apply_impulses(kRestitution, predicted, predicted_theta, now, Pass::collision)) break;
  }
  velocity_ += dv;
  omega_ += dw;
  // Contact pass: restitution ramps from -0.9 to 0 (shock propagation).
  for (int it = 0; it < kContactIterations; ++it) {
    const double restitution = (it - 9) / 10.0;
    const Vec2 predicted = position_ + kDt * velocity_;
    const double predicted_theta = theta_ + kDt * omega_;
    if (!apply_impulses(restitution, predicted, predicted_theta, now, Pass::contact)) break;
  }
  position_ += kDt * velocity_;
  theta_ += kDt * omega_;

  const auto& cols = colliders();
  for (int i = 0; i < kColliders; ++i) {
    const double b = (cols[static_cast<std::size_t>(i)].strength * impulse_[static_cast<std::size_t>(i)]).norm();
    breakage_ = std::max(breakage_, b);
  }
  if (breakage_ > kCrashBreakage) crashed_ = true;
}

}  // namespace lander::sim
