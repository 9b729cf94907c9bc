#include "lander/sim/drop.hpp"

#include <algorithm>

namespace lander::sim {

DropResult drop_test(double speed, double theta, double omega, Variant variant) {
  DropResult out;
  Lander lander;
  Pose pose;
  pose.vy = -speed;
  pose.theta = theta;
  pose.omega = omega;
  lander.initialise(pose);  // raises to the ground; this step is the impact
  out.rest_height = rest_height(theta);
  out.peak_impact = lander.breakage();
  auto resting = [&] { return lander.feet_in_contact() && lander.velocity().norm() < kLandedSpeed; };
  for (int n = 1; n <= kDropSteps; ++n) {
    lander.step(0.0, 0.0);
    out.peak_impact = std::max(out.peak_impact, lander.breakage());
    if (out.settle_steps < 0 && resting()) out.settle_steps = n;
  }
  out.crashed = lander.crashed();
  out.landed = resting() && (variant == Variant::original || !out.crashed);
  return out;
}

}  // namespace lander::sim
