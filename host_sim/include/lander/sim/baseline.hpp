// A classical feedback controller for the lander: the yardstick a learned policy must beat.
// Lateral channel: a linear state feedback on (x, vx, theta, omega), designed as a discrete LQR and
// written as a cascade with saturating profiles (lateral error -> velocity reference -> reference
// tilt -> rate reference -> RCS). Vertical channel: a descent-rate guidance law that tracks a rate
// profile of the ground clearance with the throttle, tilt-compensated.
// Stateless, no heap, deterministic: the command is a function of the world-frame observation only.
// The control law and its tuning are described in docs/baseline.md.
#pragma once
#include "lander/sim/episode.hpp"

namespace lander::sim {

// Defaults: the LQR design refined by a search in the simulator (docs/baseline.md).
struct BaselineGains {
  // Lateral channel: vx_ref = profile(x), theta_ref = clamp(k_vx (vx - vx_ref), +-tilt_limit),
  // omega_ref = profile(theta - theta_ref), rcs = clamp(k_omega (omega_ref - omega), +-R_max).
  // Unsaturated, this is the LQR law rcs = -k_theta (theta - k_x x - k_vx vx) - k_omega omega.
  double k_x = 0.0211;            // rad/m; with k_vx, the velocity reference's slope k_x / k_vx (1/s)
  double k_vx = 0.177;            // rad/(m/s)
  double k_theta = 0.661;         // 1/s^2; with k_omega, the rate reference's slope k_theta / k_omega
  double k_omega = 1.19;          // 1/s
  double attitude_brake = 0.1;    // rad/s^2, ~60 % of R_max: far from theta_ref, |omega_ref| = sqrt(2 a |e|)
  double x_brake = 0.32;          // m/s^2: far from x = 0 (beyond ~45 m), |vx_ref| = sqrt(2 a |x|)
  double vx_max = 5.0;            // m/s, cap of |vx_ref|
  double tilt_max = 0.7;          // rad, largest reference tilt (lateral acceleration ~g tan 0.7)
  double level_clearance = 0.4;   // m: below this ground clearance the tilt limit shrinks to zero
  // Vertical channel: vy_ref = profile(clearance - goal) - touchdown_speed * f, where f in [0, 1] is
  // the final-descent share and goal = hold_clearance (1 - f).
  double touchdown_speed = 0.05;  // m/s, descent rate at zero clearance (impact ~0.02)
  double descent_gain = 0.54;     // 1/s, slope of the descent profile near the goal
  double descent_brake = 0.6;     // m/s^2, deceleration the profile assumes further up
  double descent_speed_max = 4.5; // m/s
  double vertical_tau = 0.4;      // s, vertical velocity loop (a little faster than deadbeat at 0.5 s)
  double hold_clearance = 1.0;    // m, clearance held while the lateral error is large
  double aligned_x = 0.6;         // m: f = 1 (final descent) once |x| < aligned_x and |vx| < aligned_vx,
  double aligned_vx = 0.3;        // m/s  falling to f = 0 as max(|x|/aligned_x, |vx|/aligned_vx) grows
  double align_band = 12.0;       //      from 1 to 1 + align_band
  double min_cos = 0.32;          // the throttle's tilt compensation 1/cos(theta) is at most 1/min_cos
};

class BaselineController {
 public:
  explicit BaselineController(const BaselineGains& gains = {}) : gains_(gains) {}
  // One decision: the world-frame observation (x, y, vx, vy, theta, omega) in, the command out.
  Action step(const Observation& world_obs) const;
  Action operator()(const Observation& world_obs) const { return step(world_obs); }
  const BaselineGains& gains() const { return gains_; }

 private:
  BaselineGains gains_;
};

}  // namespace lander::sim
