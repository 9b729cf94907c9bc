// Portable elementary functions built only from +, -, *, /, comparisons and bit manipulation, so they
// give the same bits on every compiler, libm and target (libm's exp/log may differ by an ulp). Used
// where results must not depend on the platform: the simulator's initial-state sampler and the
// controller's optional stochastic mode. The learner's hot path uses libm through the same templates.
#pragma once
#include <bit>
#include <cstdint>
#include <limits>

// -ffast-math reorders and contracts: the controller would no longer match the learner bit for bit.
// (-ffp-contract=off, also required, has no macro to test; linking lander_fw gives it: lander_fw_flags.)
#if defined(__FAST_MATH__)
#error "lander's firmware must be compiled without -ffast-math (and with -ffp-contract=off)"
#endif

namespace lander::fw::math {

inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kPi = 3.141592653589793238462643383279502884;
inline constexpr double kInvSqrt2Pi = 0.398942280401432677939946059934381868;
inline constexpr double kSqrt2Pi = 2.506628274631000502415765284811045253;
inline constexpr double kLn2Hi = 6.93147180369123816490e-01;  // ln 2 split (Cody-Waite)
inline constexpr double kLn2Lo = 1.90821492927058770002e-10;
inline constexpr double kInvLn2 = 1.44269504088896338700e+00;

constexpr bool is_finite(double x) { return x - x == 0.0; }
constexpr bool is_nan(double x) { return x != x; }
constexpr double abs(double x) { return x < 0.0 ? -x : x; }

// 2^k as a double for k in [-1022, 1023].
constexpr double pow2i(int k) {
  return std::bit_cast<double>(static_cast<std::uint64_t>(k + 1023) << 52);
}

// Rounds to the nearest integer, halves away from zero (|x| < 2^52).
constexpr double round_nearest(double x) {
  const double shifted = x < 0.0 ? x - 0.5 : x + 0.5;
  return static_cast<double>(static_cast<std::int64_t>(shifted));
}

constexpr double exp(double x) {
  if (is_nan(x)) return x;
  if (x > 709.782712893384) return kInf;
  if (x < -745.1332191019412) return 0.0;
  const double kd = round_nearest(x * kInvLn2);
  const int k = static_cast<int>(kd);
  const double r = (x - kd * kLn2Hi) - kd * kLn2Lo;  // |r| <= ln2/2
  // Taylor series of e^r to degree 13 (truncation error below 2^-60 on |r| <= 0.35).
  double p = 1.0 / 6227020800.0;
  constexpr double kInvFact[] = {1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0,
                                 1.0 / 40320.0,     1.0 / 5040.0,     1.0 / 720.0,      1.0 / 120.0,
                                 1.0 / 24.0,        1.0 / 6.0,        0.5,              1.0,
                                 1.0};
  for (double c : kInvFact) p = p * r + c;
  if (k >= -1022 && k <= 1023) return p * pow2i(k);
  const int half = k / 2;  // outside the normal range: scale in two exact steps
  return (p * pow2i(half)) * pow2i(k - half);
}

constexpr double log(double x) {
  if (is_nan(x) || x < 0.0) return kNaN;
  if (x == 0.0) return -kInf;
  if (x == kInf) return kInf;
  int e = 0;
  if (x < 0x1.0p-1022) {  // subnormal: normalise first
    x *= 0x1.0p54;
    e = -54;
  }
  const std::uint64_t bits = std::bit_cast<std::uint64_t>(x);
  e += static_cast<int>((bits >> 52) & 0x7FF) - 1023;
  double m = std::bit_cast<double>((bits & 0x000FFFFFFFFFFFFFULL) | 0x3FF0000000000000ULL);  // [1, 2)
  if (m > 1.4142135623730951) {
    m *= 0.5;
    ++e;
  }
  // log m = 2 atanh(s), s = (m - 1)/(m + 1), |s| <= 0.1716: the odd series to s^23.
  const double s = (m - 1.0) / (m + 1.0);
  const double s2 = s * s;
  double series = 1.0 / 23.0;
  for (int n = 21; n >= 1; n -= 2) series = series * s2 + 1.0 / n;
  const double log_m = 2.0 * s * series;
  const double de = static_cast<double>(e);
  return de * kLn2Hi + (de * kLn2Lo + log_m);
}

// Standard normal density.
constexpr double normal_pdf(double x) { return kInvSqrt2Pi * exp(-0.5 * (x * x)); }

// Standard normal distribution function. |x| <= 3: Marsaglia's series
// Phi(x) = 1/2 + phi(x) (x + x^3/3 + x^5/(3*5) + ...); beyond, the Laplace continued fraction of the
// Mills ratio, evaluated by the modified Lentz method. Loops are bounded.
constexpr double normal_cdf(double x) {
  if (is_nan(x)) return x;
  if (x < -38.5) return 0.0;
  if (x > 38.5) return 1.0;
  const double ax = abs(x);
  if (ax <= 3.0) {
    double term = x;
    double sum = x;
    const double x2 = x * x;
    for (int n = 1; n < 200; ++n) {
      term *= x2 / (2 * n + 1);
      const double next = sum + term;
      if (next == sum) break;
      sum = next;
    }
    return 0.5 + sum * normal_pdf(x);
  }
  // Mills ratio R(t) = 1/(t + 1/(t + 2/(t + 3/(t + ...)))), tail = phi(t) R(t).
  constexpr double kTiny = 1e-300;
  double f = ax;
  double c = ax;
  double d = 0.0;
  for (int n = 1; n < 500; ++n) {
    d = ax + n * d;
    if (d == 0.0) d = kTiny;
    c = ax + n / c;
    if (c == 0.0) c = kTiny;
    d = 1.0 / d;
    const double delta = c * d;
    f *= delta;
    if (abs(delta - 1.0) < 1e-16) break;
  }
  const double tail = normal_pdf(ax) / f;
  return x < 0.0 ? tail : 1.0 - tail;
}

// The elementary functions the shared templates (inverse_normal_cdf, the truncated normal) need,
// portable flavour. The learner supplies a libm flavour with the same members.
struct Portable {
  static constexpr double exp(double x) { return math::exp(x); }
  static constexpr double log(double x) { return math::log(x); }
  static double sqrt(double x) { return __builtin_sqrt(x); }  // IEEE: correctly rounded everywhere
  static constexpr double pdf(double x) { return normal_pdf(x); }
  static constexpr double cdf(double x) { return normal_cdf(x); }
};

// Inverse of the standard normal distribution function: Acklam's rational approximation (relative
// error 1.15e-9), then Halley steps on Phi(x) - p. p outside (0, 1) gives -inf/+inf/NaN.
template <class M>
double inverse_normal_cdf(double p) {
  if (!(p > 0.0)) return p == 0.0 ? -kInf : kNaN;
  if (!(p < 1.0)) return p == 1.0 ? kInf : kNaN;
  constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                          1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                          6.680131188771972e+01, -1.328068155288572e+01};
  constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                          -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                          3.754408661907416e+00};
  constexpr double kLow = 0.02425;
  double x;
  if (p < kLow || p > 1.0 - kLow) {
    const double q = M::sqrt(-2.0 * M::log(p < kLow ? p : 1.0 - p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
    if (p > kLow) x = -x;
  } else {
    const double q = p - 0.5;
    const double r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
  }
  // Halley refinement, in the tail that keeps the residual small (Phi(x) near 1 loses digits).
  for (int step = 0; step < 2; ++step) {
    const double pdf = M::pdf(x);
    if (!(pdf > 1e-300)) break;
    const double err = x <= 0.0 ? M::cdf(x) - p : (1.0 - p) - M::cdf(-x);
    const double u = err / pdf;
    x -= u / (1.0 + 0.5 * x * u);
  }
  return x;
}

}  // namespace lander::fw::math
