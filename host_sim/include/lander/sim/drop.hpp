// The SPEC 1.4 drop test: feet on the ground, vertical velocity -V, no thrust; the impact happens in
// the initialisation step.
#pragma once
#include "lander/sim/episode.hpp"

namespace lander::sim {

struct DropResult {
  double peak_impact = 0.0;  // largest breakage over the flight
  bool crashed = false;
  bool landed = false;       // at the end: feet resting, |v| < 0.1 (strict: and not crashed)
  int settle_steps = -1;     // sim steps after the impact step until both feet rest; -1 if never
  double rest_height = 0.0;  // the raised initial height of the centre of mass
};

inline constexpr int kDropSteps = 40;  // 2 s after the initialisation step

DropResult drop_test(double speed, double theta = 0.0, double omega = 0.0, Variant variant = Variant::original);

}  // namespace lander::sim
