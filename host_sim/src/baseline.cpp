#include "lander/sim/baseline.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "lander/sim/host_math.hpp"

namespace lander::sim {
namespace {

using namespace constants;
constexpr double kPi = 3.141592653589793238462643383279502884;
constexpr double kNoCap = std::numeric_limits<double>::infinity();

double sign(double v) { return v < 0.0 ? -1.0 : 1.0; }

// Desired rate toward zero error: linear near zero, then the braking curve sqrt(2 a |e|), capped.
double profile(double error, double gain, double brake, double cap) {
  const double m = std::abs(error);
  return -sign(error) * std::min({gain * m, std::sqrt(2.0 * brake * m), cap});
}

}  // namespace

Action BaselineController::step(const Observation& o) const {
  const BaselineGains& k = gains_;
  const double x = o[0], y = o[1], vx = o[2], vy = o[3], theta = o[4], omega = o[5];
  const double clearance = y - rest_height(theta);

  // Descent guidance: hold a clearance while the lateral error is large, fading to the final descent
  // (to the ground, arriving at the touchdown speed) as the error shrinks below the alignment bounds.
  const double miss = std::max(std::abs(x) / k.aligned_x, std::abs(vx) / k.aligned_vx);
  const double final_descent = std::clamp((1.0 + k.align_band - miss) / k.align_band, 0.0, 1.0);
  const double goal = k.hold_clearance * (1.0 - final_descent);
  const double vy_ref = profile(clearance - goal, k.descent_gain, k.descent_brake, k.descent_speed_max) -
                        k.touchdown_speed * final_descent;
  const double ay = std::max(0.0, kGravity + (vy_ref - vy) / k.vertical_tau);

  // Lateral channel: the profiles are linear near zero (the LQR law) and bend to braking curves
  // further out, so a saturated actuator never has to undo an overshoot.
  const double tilt_limit = k.tilt_max * std::clamp(clearance / k.level_clearance, 0.0, 1.0);
  const double lateral_gain = k.k_x / k.k_vx;
  const double vx_ref = profile(x, lateral_gain, k.x_brake, k.vx_max);
  const double theta_ref = std::clamp(k.k_vx * (vx - vx_ref), -tilt_limit, tilt_limit);
  const double e = std::remainder(theta - theta_ref, 2.0 * kPi);
  const double omega_ref = profile(e, k.k_theta / k.k_omega, k.attitude_brake, kNoCap);
  const double rcs = std::clamp(k.k_omega * (omega_ref - omega), -kRcsMax, kRcsMax);

  // Thrust along the body axis: divide by cos(theta) so the vertical acceleration is the one asked for.
  const double thrust = std::clamp(ay / std::max(host_math::cos(theta), k.min_cos), 0.0, kThrustMax);
  return {thrust, rcs};
}

}  // namespace lander::sim
