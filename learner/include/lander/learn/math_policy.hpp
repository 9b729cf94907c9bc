// The math policy of the learner's hot path: the library `--math` chose for the process
// (sim::MathLibrary: libm by default, or lander's portable functions). Same members as
// fw::math::Portable, so the shared truncated-normal code takes either.
#pragma once
#include <cmath>

#include "lander/fw/math.hpp"
#include "lander/sim/host_math.hpp"

namespace lander::learn {

struct HostMath {
  static double exp(double x) { return sim::host_math::exp(x); }
  static double log(double x) { return sim::host_math::log(x); }
  static double sqrt(double x) { return std::sqrt(x); }  // correctly rounded everywhere (IEEE 754)
  static double pdf(double x) { return fw::math::kInvSqrt2Pi * sim::host_math::exp(-0.5 * (x * x)); }
  static double cdf(double x) { return sim::host_math::normal_cdf(x); }
};

}  // namespace lander::learn
