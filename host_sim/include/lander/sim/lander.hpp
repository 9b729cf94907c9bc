// The 2-D rigid-body Apollo lunar module (SPEC 1): thrust and RCS as accelerations, eight colliders
// with leg-strength matrices, impulse-based collision and contact after Guendelman, Bridson and
// Fedkiw (2003), Coulomb friction and the impact stress ("breakage"). Fixed-size Eigen types only;
// a step touches no heap.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>

namespace lander::sim {

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;

namespace constants {
inline constexpr double kGravity = 1.622;            // m/s^2, along -y
inline constexpr double kMass = 11036.4;             // kg
inline constexpr double kInertia = 28258.7;          // kg m^2
inline constexpr double kThrustMax = 45040.8 / kMass;  // m/s^2 (4.081113406545613)
inline constexpr double kRcsMax = 6.0 * 444.82 * 1.7001 / kInertia;  // rad/s^2 (0.16056757359680382)
inline constexpr double kWidth = 9.07;               // m, unit of the distance penalty
inline constexpr double kRestitution = 0.2;
inline constexpr double kStaticFriction = 1.0;
inline constexpr double kKineticFriction = 0.9;
inline constexpr double kDt = 0.05;                  // s, 20 Hz
inline constexpr int kCollisionIterations = 5;
inline constexpr int kContactIterations = 10;
inline constexpr double kAxialStrength = 3.0e4;      // N s
inline constexpr double kShearStrength = 1.2e4;      // N s
inline constexpr double kCrashBreakage = 1.0;
inline constexpr int kColliders = 8;
inline constexpr int kLeftFoot = 0;
inline constexpr int kRightFoot = 1;
}  // namespace constants

struct Collider {
  Vec2 position;  // body frame, metres from the centre of mass
  Mat2 strength;  // maps a body-frame impulse (N s) to the stress vector whose norm is the breakage
};

// The eight colliders of SPEC 1.2, built from the lander picture's image coordinates.
const std::array<Collider, constants::kColliders>& colliders();
// Largest collider distance from the centre of mass (5.292213 m).
double bounding_radius();
// Height of the centre of mass at which the lowest collider touches y = 0 for attitude theta.
double rest_height(double theta);

struct Pose {
  double x = 0, y = 0, vx = 0, vy = 0, theta = 0, omega = 0;
};

class Lander {
 public:
  Lander();

  // SPEC 1.3 initialisation: raise y so no collider is below ground, reset breakage, the crash
  // latch and the actions, then run one ordinary sim step with zero thrust and RCS.
  void initialise(const Pose& pose);

  // One 1/20 s step. Commands are accelerations, clipped to [0, T_max] and [-R_max, R_max].
  void step(double thrust, double rcs);

  const Vec2& position() const { return position_; }
  const Vec2& velocity() const { return velocity_; }
  double theta() const { return theta_; }
  double omega() const { return omega_; }
  Pose pose() const { return {position_.x(), position_.y(), velocity_.x(), velocity_.y(), theta_, omega_}; }

  // Running maximum of every collider's impact stress since the last reset_breakage().
  double breakage() const { return breakage_; }
  void reset_breakage() { breakage_ = 0.0; }
  // Latched when the breakage exceeds 1 in any step since initialise().
  bool crashed() const { return crashed_; }
  void latch_crash() { crashed_ = true; }

  // Per-collider flags of the last step: an impulse was applied in the collision / contact pass.
  bool collided(int i) const { return collided_[static_cast<std::size_t>(i)]; }
  bool contacted(int i) const { return contacted_[static_cast<std::size_t>(i)]; }
  // Both feet took an impulse in the last step's contact pass.
  bool feet_in_contact() const {
    return contacted(constants::kLeftFoot) && contacted(constants::kRightFoot);
  }
  // Body-frame impulse accumulated by collider i over the last step.
  const Vec2& impulse(int i) const { return impulse_[static_cast<std::size_t>(i)]; }
  // The commands of the last step after clipping.
  double applied_thrust() const { return applied_thrust_; }
  double applied_rcs() const { return applied_rcs_; }

 private:
  enum class Pass { collision, contact };
  struct StepRotation {
    double sin, cos;
  };
  // One Gauss-Seidel sweep over the colliders at the predicted pose; true if any was processed.
  bool apply_impulses(double restitution, const Vec2& predicted_position, double predicted_theta,
                      const StepRotation& now, Pass pass);

  Vec2 position_ = Vec2::Zero();
  Vec2 velocity_ = Vec2::Zero();
  double theta_ = 0.0;
  double omega_ = 0.0;
  double breakage_ = 0.0;
  bool crashed_ = false;
  double applied_thrust_ = 0.0;
  double applied_rcs_ = 0.0;
  std::array<Vec2, constants::kColliders> impulse_;
  std::array<bool, constants::kColliders> collided_{};
  std::array<bool, constants::kColliders> contacted_{};
};

}  // namespace lander::sim
