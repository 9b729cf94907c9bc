// The math policy of the learner's hot path: libm (fast, accurate; reproducible for one build).
// Same members as fw::math::Portable, so the shared truncated-normal code takes either.
#pragma once
#include <cmath>

#include "lander/fw/math.hpp"

namespace lander::learn {

struct LibmMath {
  static double exp(double x) { return std::exp(x); }
  static double log(double x) { return std::log(x); }
  static double sqrt(double x) { return std::sqrt(x); }
  static double pdf(double x) { return fw::math::kInvSqrt2Pi * std::exp(-0.5 * (x * x)); }
  static double cdf(double x) { return 0.5 * std::erfc(-x * 0.70710678118654752440); }
};

}  // namespace lander::learn
