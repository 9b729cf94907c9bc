// Portable elementary functions built only from +, -, *, /, comparisons and bit manipulation, so they
// give the same bits on every compiler, libm and target (libm's exp/log may differ by an ulp). Used
// where results must not depend on the platform: the simulator's initial-state sampler, the
// controller's optional stochastic mode, and the simulator and learner when run with
// `--math portable` (sim::MathLibrary); otherwise the learner's hot path uses libm through the same
// templates.
#pragma once
#include <bit>
#include <cstdint>
#include <limits>

// -ffast-math reorders and contracts: the controller would no longer match the learner bit for bit.
// Its parts are refused one by one where the compiler says so: -ffinite-math-only would also let the
// compiler assume away the NaN and infinity tests that route a bad observation to the fault path.
// Excess precision (x87) would change the sums' bits. (-ffp-contract=off, also required, has no
// macro to test; linking lander_fw gives it: lander_fw_flags.)
#if defined(__FAST_MATH__) || (defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__) || \
    defined(__ASSOCIATIVE_MATH__) || defined(__RECIPROCAL_MATH__) || defined(__NO_SIGNED_ZEROS__)
#error "lander's firmware must be compiled without -ffast-math or any of its parts (and with -ffp-contract=off)"
#endif
#if defined(__FLT_EVAL_METHOD__) && __FLT_EVAL_METHOD__ != 0
#error "lander's firmware needs double arithmetic without excess precision (on x86, SSE2, not x87)"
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

// By the bits, not by comparisons, so that no flag (clang's -fno-honor-nans defines no macro) can
// let the compiler assume the answer. The high word alone decides finiteness; a NaN is a high word
// above infinity's once the low word's bits are folded into its lowest bit.
constexpr std::uint32_t magnitude_high_word(double x) {
  return static_cast<std::uint32_t>(std::bit_cast<std::uint64_t>(x) >> 32) & 0x7FFFFFFFu;
}
constexpr bool is_finite(double x) { return (magnitude_high_word(x) & 0x7FF00000u) != 0x7FF00000u; }
constexpr bool is_nan(double x) {
  const auto low = static_cast<std::uint32_t>(std::bit_cast<std::uint64_t>(x));
  return (magnitude_high_word(x) | static_cast<std::uint32_t>(low != 0)) > 0x7FF00000u;
}
constexpr double abs(double x) {  // the sign bit cleared: no branch
  return std::bit_cast<double>(std::bit_cast<std::uint64_t>(x) & 0x7FFFFFFFFFFFFFFFULL);
}

// True when the code this is inlined into rounds a * b + c as two operations, as the learner does;
// false when it contracts them into a fused multiply-add (-ffp-contract=fast, or clang's "on", on a
// machine with one), which no macro shows. Operands behind volatile, so the compiler cannot fold it.
[[gnu::always_inline]] inline bool multiply_add_unfused() {
  volatile double a = 1.0 + 0x1p-30, b = 1.0 - 0x1p-30, c = -1.0;
  const double x = a, y = b, z = c;
  return x * y + z == 0.0;  // the product 1 - 2^-60 rounds to 1; fused, the sum is -2^-60
}

// 2^k as a double for k in [-1022, 1023].
constexpr double pow2i(int k) {
  return std::bit_cast<double>(static_cast<std::uint64_t>(k + 1023) << 52);
}

// One of two doubles. On Arm by a mask of their bits, not a branch: compilers turn a ?: of doubles
// into one on ARMv7-M (no conditional move of floating-point registers; on the M4F, where the
// comparison is a library call, always). Elsewhere, where the host's timing is not the contract,
// the compiler chooses (a ?: is faster on x86-64). The value is the same either way.
constexpr double select(bool c, double a, double b) {
#if defined(__arm__)
  const std::uint64_t m = 0 - static_cast<std::uint64_t>(c);
  return std::bit_cast<double>((std::bit_cast<std::uint64_t>(a) & m) | (std::bit_cast<std::uint64_t>(b) & ~m));
#else
  return c ? a : b;
#endif
}

// The same for 32-bit integers (a name of its own: int32_t is long on arm-none-eabi, int on the
// host). GCC for Arm compiles some integer ?: to a branch even when optimising.
constexpr std::int32_t select_i32(bool c, std::int32_t a, std::int32_t b) {
#if defined(__arm__)
  const std::int32_t m = -static_cast<std::int32_t>(c);
  return (a & m) | (b & ~m);
#else
  return c ? a : b;
#endif
}

// Rounds to the nearest integer, halves away from zero (|x| < 2^31: a 32-bit conversion, which
// ARMv7-M and x86 do in one instruction, where a 64-bit one is a library call).
constexpr double round_nearest(double x) {
  const double shifted = select(x < 0.0, x - 0.5, x + 0.5);
  return static_cast<double>(static_cast<std::int32_t>(shifted));
}

// exp, log and normal_cdf below take the same instruction path for every argument (the controller's
// stochastic step is constant-path, SPEC 6): special cases are computed alongside and selected, not
// branched to, conditions are combined with | rather than ||, and loops run a fixed count.

// e^r for |r| <= ln2/2: its Taylor series to degree 13 (truncation error below 2^-60 on |r| <= 0.35).
constexpr double exp_taylor(double r) {
  double p = 1.0 / 6227020800.0;
  constexpr double kInvFact[] = {1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0,
                                 1.0 / 40320.0,     1.0 / 5040.0,     1.0 / 720.0,      1.0 / 120.0,
                                 1.0 / 24.0,        1.0 / 6.0,        0.5,              1.0,
                                 1.0};
  for (double c : kInvFact) p = p * r + c;
  return p;
}

// log m for m in [sqrt(2)/2, sqrt(2)]: 2 atanh(s), s = (m - 1)/(m + 1), |s| <= 0.1716, the odd
// series to s^23.
constexpr double log_near_one(double m) {
  const double s = (m - 1.0) / (m + 1.0);
  const double s2 = s * s;
  double series = 1.0 / 23.0;
  for (int n = 21; n >= 1; n -= 2) series = series * s2 + 1.0 / n;
  return 2.0 * s * series;
}

// Beyond these e^x is +inf, or below half the smallest subnormal (0).
inline constexpr double kExpOverflow = 709.782712893384;
inline constexpr double kExpUnderflow = -745.1332191019412;

constexpr double exp(double x) {
  // NaN and the saturated ranges are selected at the end; the polynomial runs on a clamped
  // argument (a NaN must not reach the integer conversion).
  const bool nan = is_nan(x), over = x > kExpOverflow, under = x < kExpUnderflow;
  const double xc = select(nan, 0.0, select(over, kExpOverflow, select(under, kExpUnderflow, x)));
  const double kd = round_nearest(xc * kInvLn2);
  const int k = static_cast<int>(kd);
  const double r = (xc - kd * kLn2Hi) - kd * kLn2Lo;  // |r| <= ln2/2
  const double p = exp_taylor(r);
  // 2^k in two exact steps: the one rounding of p 2^k wherever the result is subnormal or beyond
  // 2^1023, and exact (the same bits as one step) everywhere else.
  const int half = k / 2;
  const double scaled = (p * pow2i(half)) * pow2i(k - half);
  return select(nan, x, select(over, kInf, select(under, 0.0, scaled)));
}

// x = 2^e m with m in [sqrt(2)/2, sqrt(2)], for log and log10 (negative, zero, infinite and NaN x
// give some e and m: the callers select their results away).
struct LogReduced {
  int e;
  double m;
};
constexpr LogReduced log_reduce(double x) {
  const bool subnormal = x < 0x1.0p-1022;  // normalised first
  const double xn = select(subnormal, x * 0x1.0p54, x);
  const std::uint64_t bits = std::bit_cast<std::uint64_t>(xn);
  int e = static_cast<int>((bits >> 52) & 0x7FF) - 1023 - 54 * static_cast<int>(subnormal);
  double m = std::bit_cast<double>((bits & 0x000FFFFFFFFFFFFFULL) | 0x3FF0000000000000ULL);  // [1, 2)
  const bool upper = m > 1.4142135623730951;
  m = select(upper, m * 0.5, m);
  e += static_cast<int>(upper);
  return {e, m};
}

constexpr double log(double x) {
  const LogReduced r = log_reduce(x);
  const double log_m = log_near_one(r.m);
  const double de = static_cast<double>(r.e);
  const double finite = de * kLn2Hi + (de * kLn2Lo + log_m);
  return select(is_nan(x) | (x < 0.0), kNaN, select(x == 0.0, -kInf, select(x == kInf, kInf, finite)));
}

// sin and cos (not used by the controller: the host's portable mode, sim::MathLibrary). The
// argument is reduced by the nearest multiple k of pi/2 (Cody-Waite: pi/2 as three parts of at most
// 22 bits and a fourth, so that each k * part is exact for |k| < 2^31), then the Taylor series on
// |r| <= pi/4, to r^17 for sin and r^18 for cos (truncation below 2^-63). Beyond 3.3e9 rad, and
// for an infinity, NaN (the simulator's attitude stays below 3e4 rad in a 600 s episode).
inline constexpr double kTwoOverPi = 0x1.45f306dc9c883p-1;
inline constexpr double kPiOver2Parts[] = {0x1.921fb0p+0, 0x1.5110bp-22, 0x1.184698p-44, 0x1.3198a2e037073p-69};
inline constexpr double kTrigLimit = 3.3e9;  // 2^31 pi/2 is 3.37e9

constexpr double sin_taylor(double r) {
  const double r2 = r * r;
  double p = 1.0 / 355687428096000.0;
  constexpr double kCoefficients[] = {-1.0 / 1307674368000.0, 1.0 / 6227020800.0, -1.0 / 39916800.0,
                                      1.0 / 362880.0,         -1.0 / 5040.0,     1.0 / 120.0,
                                      -1.0 / 6.0};
  for (double c : kCoefficients) p = p * r2 + c;
  return r + r * (r2 * p);
}

constexpr double cos_taylor(double r) {
  const double r2 = r * r;
  double p = 1.0 / 6402373705728000.0;
  constexpr double kCoefficients[] = {-1.0 / 20922789888000.0, 1.0 / 87178291200.0, -1.0 / 479001600.0,
                                      1.0 / 3628800.0,         -1.0 / 40320.0,     1.0 / 720.0,
                                      -1.0 / 24.0,             0.5};
  for (double c : kCoefficients) p = p * r2 + c;
  return 1.0 - r2 * p;
}

// sin(x) for quadrant_shift 0, cos(x) for 1 (cos x = sin(x + pi/2)).
constexpr double sin_quadrant(double x, std::int32_t quadrant_shift) {
  const bool defined = abs(x) <= kTrigLimit;  // false for NaN and infinities too
  const double xc = select(defined, x, 0.0);
  const double kd = round_nearest(xc * kTwoOverPi);
  const double r = (((xc - kd * kPiOver2Parts[0]) - kd * kPiOver2Parts[1]) - kd * kPiOver2Parts[2]) -
                   kd * kPiOver2Parts[3];
  const std::int32_t quadrant = (static_cast<std::int32_t>(kd) + quadrant_shift) & 3;
  const double s = sin_taylor(r), c = cos_taylor(r);
  const double v = select((quadrant & 1) != 0, c, s);
  return select(defined, select((quadrant & 2) != 0, -v, v), kNaN);
}

constexpr double sin(double x) { return select(x == 0.0, x, sin_quadrant(x, 0)); }  // keeps -0
constexpr double cos(double x) { return sin_quadrant(x, 1); }

// log10 in its own terms rather than log(x) / ln 10, which rounds twice and takes log's own error
// into a smaller binade (5 ulp from glibc's near 1, the impact penalty's log10(1 + b)). With
// x = 2^e (1 + f): log(1 + f) = f - (f^2/2 - s (f^2/2 + R(s^2))), s = f / (2 + f), its leading part
// f - f^2/2 cut to 21 significant bits so that its product with the 21-bit head of 1/ln 10 is exact,
// and e log10(2) in two parts (tests/test_math.cpp: within 2 ulp of glibc's, whose own log10 is
// up to 1.5 ulp off where they differ most).
inline constexpr double kInvLn10Hi = 0x1.bcb7bp-2;  // 1/ln 10 = hi + lo, hi of 21 bits
inline constexpr double kInvLn10Lo = 0x1.526e50e32a6abp-26;
inline constexpr double kLog10Of2Hi = 0x1.34413509f78p-2;  // log10 2 = hi + lo, hi of 42 bits
inline constexpr double kLog10Of2Lo = 0x1.fef311f12b358p-46;

constexpr double log10(double x) {
  const LogReduced reduced = log_reduce(x);
  const double f = reduced.m - 1.0;  // exact (Sterbenz)
  const double s = f / (2.0 + f);
  const double z = s * s;
  double r = 2.0 / 23.0;  // R = sum over k >= 1 of 2 z^k / (2k + 1), to k = 11 (|s| <= 0.1716)
  for (int k = 10; k >= 1; --k) r = r * z + 2.0 / (2 * k + 1);
  r = r * z;
  const double hfsq = 0.5 * (f * f);
  const double hi = std::bit_cast<double>(std::bit_cast<std::uint64_t>(f - hfsq) & 0xFFFFFFFF00000000ULL);
  const double lo = ((f - hi) - hfsq) + s * (hfsq + r);
  const double de = static_cast<double>(reduced.e);
  const double value_hi = hi * kInvLn10Hi;  // exact
  const double e_hi = de * kLog10Of2Hi;     // exact
  const double sum = e_hi + value_hi;
  const double value_lo = (de * kLog10Of2Lo + ((lo + hi) * kInvLn10Lo + lo * kInvLn10Hi)) + ((e_hi - sum) + value_hi);
  const double finite = sum + value_lo;
  return select(is_nan(x) | (x < 0.0), kNaN, select(x == 0.0, -kInf, select(x == kInf, kInf, finite)));
}

// Standard normal density.
constexpr double normal_pdf(double x) { return kInvSqrt2Pi * exp(-0.5 * (x * x)); }

// Standard normal distribution function. |x| <= 3: Marsaglia's series
// Phi(x) = 1/2 + phi(x) (x + x^3/3 + x^5/(3*5) + ...), a fixed 40 terms, its sum frozen from the
// term that no longer changes it (at most 32 on [-3, 3]: the bits of an early exit). Beyond: the
// Laplace continued fraction of the Mills ratio, evaluated backward from a fixed depth of 64 (at
// t >= 3 its truncation is far below an ulp; within 0.5 ulp where the forward Lentz method this
// replaced was off by up to 9). Both are computed for every x, on arguments clamped into their
// ranges, and one is selected (tests/test_math.cpp checks the counts, the bits and the accuracy).
inline constexpr int kCdfSeriesTerms = 40;
inline constexpr int kCdfFractionDepth = 64;
inline constexpr double kCdfSeriesBound = 3.0;  // the series for |x| up to this, the fraction beyond
inline constexpr double kCdfSaturation = 38.5;  // beyond this Phi is 0 or 1 in doubles

// 1/R(t) = t + 1/(t + 2/(t + 3/(t + ...))), the Mills ratio's continued fraction from its fixed
// depth: the tail beyond t is phi(t) R(t).
constexpr double inverse_mills_ratio(double t) {
  double f = t;
  for (int n = kCdfFractionDepth; n >= 1; --n) f = t + n / f;
  return f;
}

constexpr double normal_cdf(double x) {
  const double ax = abs(x);
  const bool in_series = ax <= kCdfSeriesBound;
  const double pdf = normal_pdf(x);  // = phi(|x|)
  const double xs = select(in_series, x, 0.0);  // NaN included: the series gets a harmless 0
  double term = xs;
  double sum = xs;
  const double x2 = xs * xs;
  bool done = false;
  for (int n = 1; n <= kCdfSeriesTerms; ++n) {
    term *= x2 / (2 * n + 1);
    const double next = sum + term;
    done = done | (next == sum);
    sum = select(done, sum, next);
  }
  const double central = 0.5 + sum * pdf;
  const double t = select(!in_series & (ax <= kCdfSaturation), ax, kCdfSeriesBound);
  const double tail = pdf / inverse_mills_ratio(t);
  const double outer = select(x < 0.0, tail, 1.0 - tail);
  return select(is_nan(x), x,
                select(x < -kCdfSaturation, 0.0, select(x > kCdfSaturation, 1.0, select(in_series, central, outer))));
}

// normal_cdf's bits by branches: the series only while it changes the sum, or the fraction alone.
// For the host's `--math portable`, where time is not the contract and the constant path's work on
// both branches costs the learner about a tenth of its time (tests/test_math.cpp: the same bits).
inline double normal_cdf_branching(double x) {
  if (is_nan(x)) return x;
  if (x < -kCdfSaturation) return 0.0;
  if (x > kCdfSaturation) return 1.0;
  const double ax = abs(x);
  const double pdf = normal_pdf(x);
  if (ax <= kCdfSeriesBound) {
    double term = x;
    double sum = x;
    const double x2 = x * x;
    for (int n = 1; n <= kCdfSeriesTerms; ++n) {
      term *= x2 / (2 * n + 1);
      const double next = sum + term;
      if (next == sum) break;
      sum = next;
    }
    return 0.5 + sum * pdf;
  }
  const double tail = pdf / inverse_mills_ratio(ax);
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

namespace acklam {  // the approximation's coefficients: central a/b, tails c/d, the tails below kLow
inline constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                               1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
inline constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                               6.680131188771972e+01, -1.328068155288572e+01};
inline constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                               -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
inline constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                               3.754408661907416e+00};
inline constexpr double kLow = 0.02425;
}  // namespace acklam

// Inverse of the standard normal distribution function: Acklam's rational approximation (relative
// error 1.15e-9), then Halley steps on Phi(x) - p. p outside (0, 1) gives -inf/+inf/NaN. Like the
// functions above, one path for every p: both regions computed, one selected; a Halley step that
// cannot be taken (phi(x) below 1e-300) leaves x, and so the next one, unchanged.
template <class M>
double inverse_normal_cdf(double p) {
  using acklam::a, acklam::b, acklam::c, acklam::d, acklam::kLow;
  const bool inside = (p > 0.0) & (p < 1.0);  // NaN: false
  const double pp = select(inside, p, 0.5);
  const bool low = pp < kLow;
  const bool in_tail = low | (pp > 1.0 - kLow);
  // The tail's q for a central p is computed too (from the nearer tail's probability, >= kLow).
  const double q_tail = M::sqrt(-2.0 * M::log(select(low, pp, 1.0 - pp)));
  const double x_tail = (((((c[0] * q_tail + c[1]) * q_tail + c[2]) * q_tail + c[3]) * q_tail + c[4]) * q_tail + c[5]) /
                        ((((d[0] * q_tail + d[1]) * q_tail + d[2]) * q_tail + d[3]) * q_tail + 1.0);
  const double q = pp - 0.5;
  const double r = q * q;
  const double x_central = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
                           (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
  double x = select(in_tail, select(pp > kLow, -x_tail, x_tail), x_central);
  // Halley refinement, in the tail that keeps the residual small (Phi(x) near 1 loses digits):
  // Phi(-|x|) serves both sides.
  bool stopped = false;
  for (int step = 0; step < 2; ++step) {
    const double pdf = M::pdf(x);
    stopped = stopped | !(pdf > 1e-300);
    const double lower = M::cdf(-abs(x));
    const double err = select(x <= 0.0, lower - pp, (1.0 - pp) - lower);
    const double u = err / pdf;
    x = select(stopped, x, x - u / (1.0 + 0.5 * x * u));
  }
  return select(inside, x, select(p == 0.0, -kInf, select(p == 1.0, kInf, kNaN)));
}

}  // namespace lander::fw::math
