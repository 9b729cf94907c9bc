// The portable elementary functions (firmware/include/lander/fw/math.hpp) and the truncated normal:
// constant-path since the controller's stochastic step must be (SPEC 6), they must give exactly the
// bits of their earlier branching, early-exit forms (kept below as the oracle: every recorded
// stochastic flight and every initial state depends on them), converge within their fixed term
// counts, and agree with libm.
#include <catch2/catch.hpp>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "lander/fw/math.hpp"
#include "lander/fw/rng.hpp"
#include "lander/fw/samplers.hpp"

namespace math = lander::fw::math;
using lander::fw::Rng;

namespace {

// The branching forms, as they were before the functions became constant-path (the polynomial cores
// and coefficients are shared: what is compared is the branching).
namespace early_exit {
using math::abs;
using math::is_nan;
using math::kInf;
using math::kNaN;

double exp(double x) {
  if (is_nan(x)) return x;
  if (x > 709.782712893384) return kInf;
  if (x < -745.1332191019412) return 0.0;
  const double kd = math::round_nearest(x * math::kInvLn2);
  const int k = static_cast<int>(kd);
  const double r = (x - kd * math::kLn2Hi) - kd * math::kLn2Lo;
  const double p = math::exp_taylor(r);
  if (k >= -1022 && k <= 1023) return p * math::pow2i(k);
  const int half = k / 2;
  return (p * math::pow2i(half)) * math::pow2i(k - half);
}

double log(double x) {
  if (is_nan(x) || x < 0.0) return kNaN;
  if (x == 0.0) return -kInf;
  if (x == kInf) return kInf;
  int e = 0;
  if (x < 0x1.0p-1022) {
    x *= 0x1.0p54;
    e = -54;
  }
  const std::uint64_t bits = std::bit_cast<std::uint64_t>(x);
  e += static_cast<int>((bits >> 52) & 0x7FF) - 1023;
  double m = std::bit_cast<double>((bits & 0x000FFFFFFFFFFFFFULL) | 0x3FF0000000000000ULL);
  if (m > 1.4142135623730951) {
    m *= 0.5;
    ++e;
  }
  const double log_m = math::log_near_one(m);
  const double de = static_cast<double>(e);
  return de * math::kLn2Hi + (de * math::kLn2Lo + log_m);
}

double pdf(double x) { return math::kInvSqrt2Pi * exp(-0.5 * (x * x)); }

// terms: how many the series or the fraction took before it stopped.
double cdf(double x, int* terms = nullptr) {
  if (is_nan(x)) return x;
  if (x < -38.5) return 0.0;
  if (x > 38.5) return 1.0;
  const double ax = abs(x);
  int n = 1;
  if (ax <= 3.0) {
    double term = x;
    double sum = x;
    const double x2 = x * x;
    for (; n < 200; ++n) {
      term *= x2 / (2 * n + 1);
      const double next = sum + term;
      if (next == sum) break;
      sum = next;
    }
    if (terms != nullptr) *terms = n;
    return 0.5 + sum * pdf(x);
  }
  constexpr double kTiny = 1e-300;
  double f = ax;
  double c = ax;
  double d = 0.0;
  for (; n < 500; ++n) {
    d = ax + n * d;
    if (d == 0.0) d = kTiny;
    c = ax + n / c;
    if (c == 0.0) c = kTiny;
    d = 1.0 / d;
    const double delta = c * d;
    f *= delta;
    if (abs(delta - 1.0) < 1e-16) break;
  }
  if (terms != nullptr) *terms = n;
  const double tail = pdf(ax) / f;
  return x < 0.0 ? tail : 1.0 - tail;
}

// The branching inverse and sample over the current normal CDF: what they must equal is their
// restructuring, whatever the CDF.
struct Math {
  static double exp(double x) { return early_exit::exp(x); }
  static double log(double x) { return early_exit::log(x); }
  static double sqrt(double x) { return __builtin_sqrt(x); }
  static double pdf(double x) { return early_exit::pdf(x); }
  static double cdf(double x) { return math::normal_cdf(x); }
};

double inverse_normal_cdf(double p) {
  using M = Math;
  if (!(p > 0.0)) return p == 0.0 ? -kInf : kNaN;
  if (!(p < 1.0)) return p == 1.0 ? kInf : kNaN;
  using math::acklam::a, math::acklam::b, math::acklam::c, math::acklam::d, math::acklam::kLow;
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
  for (int step = 0; step < 2; ++step) {
    const double pdf = M::pdf(x);
    if (!(pdf > 1e-300)) break;
    const double err = x <= 0.0 ? M::cdf(x) - p : (1.0 - p) - M::cdf(-x);
    const double u = err / pdf;
    x -= u / (1.0 + 0.5 * x * u);
  }
  return x;
}

// The truncated normal's sample, branching on the side.
double truncated_sample(double mu, double sigma, double lo, double hi, double u) {
  const double alpha = (lo - mu) / sigma;
  const double beta = (hi - mu) / sigma;
  const auto cdf = Math::cdf;
  const double mass = alpha > 0.0 ? cdf(-alpha) - cdf(-beta) : cdf(beta) - cdf(alpha);
  double a;
  if (alpha > 0.0) {
    a = mu - sigma * inverse_normal_cdf(cdf(-beta) + u * mass);
  } else {
    a = mu + sigma * inverse_normal_cdf(cdf(alpha) + u * mass);
  }
  return a < lo ? lo : (a > hi ? hi : a);
}
}  // namespace early_exit

bool same_bits(double a, double b) {
  return (a != a && b != b) || std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

// Arguments across a range: a fine grid plus random points.
std::vector<double> arguments(double lo, double hi, int grid, int random, std::uint64_t seed) {
  std::vector<double> out;
  for (int i = 0; i <= grid; ++i) out.push_back(lo + (hi - lo) * i / grid);
  Rng rng(seed);
  for (int i = 0; i < random; ++i) out.push_back(rng.uniform(lo, hi));
  return out;
}

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kSpecial[] = {kNaN, -kNaN, kInf, -kInf, 0.0, -0.0, 0x1p-1074, -0x1p-1074, 0x1p-1022, 0x1.fffffffffffffp-1023,
                           std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(), 1.0, -1.0,
                           709.782712893384, 709.7827128933841, -745.1332191019412, -745.1332191019413, 3.0,
                           -3.0, std::nextafter(3.0, 4.0), std::nextafter(-3.0, -4.0), 38.5, -38.5,
                           std::nextafter(38.5, 39.0), std::nextafter(-38.5, -39.0), 0.02425, 1.0 - 0.02425,
                           0.5, 1e-300, 1.0 - 0x1p-53};

}  // namespace

TEST_CASE("exp and log give the bits of their branching forms") {
  std::vector<double> xs = arguments(-760.0, 720.0, 200000, 100000, 1);
  for (const double x : kSpecial) xs.push_back(x);
  for (const double x : xs) {
    INFO("x = " << x);
    REQUIRE(same_bits(math::exp(x), early_exit::exp(x)));
  }
  // log over every binade, subnormals included: random bit patterns of every sign and exponent.
  Rng rng(2);
  std::vector<double> ys(std::begin(kSpecial), std::end(kSpecial));
  for (int i = 0; i < 300000; ++i) ys.push_back(std::bit_cast<double>(rng.next()));
  for (int i = 0; i < 100000; ++i) ys.push_back(rng.uniform(0.5, 2.0));
  for (const double y : ys) {
    INFO("y = " << y);
    REQUIRE(same_bits(math::log(y), early_exit::log(y)));
  }
}

// The Mills ratio's continued fraction in long double, 200 deep, times phi at the same rounded
// argument -x^2/2 (whose rounding moves any double exp by up to x^2 2^-53): the tail's reference.
double reference_tail(double x) {
  const long double t = std::abs(static_cast<long double>(x));
  long double f = t;
  for (int n = 200; n >= 1; --n) f = t + n / f;
  const long double pdf = 0.398942280401432677939946059934381868L * std::exp(static_cast<long double>(-0.5 * (x * x)));
  return static_cast<double>(pdf / f);
}

TEST_CASE("the normal CDF: the series' bits and term count, the tail's accuracy") {
  std::vector<double> xs = arguments(-40.0, 40.0, 400000, 100000, 3);
  const std::vector<double> near_three = arguments(2.999, 3.001, 20000, 0, 0);
  xs.insert(xs.end(), near_three.begin(), near_three.end());
  for (const double x : kSpecial) xs.push_back(x);
  int series_terms = 0;
  double worst_tail = 0, worst_old_tail = 0;
  for (const double x : xs) {
    INFO("x = " << x);
    int terms = 0;
    const double before = early_exit::cdf(x, &terms);
    const double now = math::normal_cdf(x);
    REQUIRE(same_bits(math::normal_cdf_branching(x), now));  // the host's --math portable
    const double ax = std::abs(x);
    if (!(ax > 3.0 && ax <= 38.5)) {  // the series, the saturated ends and NaN: the same bits
      REQUIRE(same_bits(now, before));
      if (ax <= 3.0) series_terms = std::max(series_terms, terms);
      continue;
    }
    // The tail (the smaller of Phi and 1 - Phi, which the continued fraction gives).
    const double small_now = x < 0.0 ? now : 1.0 - now;
    const double small_before = x < 0.0 ? before : 1.0 - before;
    const double ref = reference_tail(x);
    if (x < 0.0 && ref > 0x1p-1000) {  // 1 - tail rounds away the digits compared here; subnormals have fewer
      worst_tail = std::max(worst_tail, std::abs(small_now - ref) / ref);
      worst_old_tail = std::max(worst_old_tail, std::abs(small_before - ref) / ref);
    } else {
      REQUIRE(std::abs(small_now - small_before) <= 0x1p-52);
    }
  }
  INFO("tail: relative error " << worst_tail / 0x1p-52 << " ulp, the forward Lentz form " << worst_old_tail / 0x1p-52);
  // The series' fixed count is what its early exit needed, with room; math.hpp quotes the maximum.
  CHECK(series_terms == 32);
  CHECK(series_terms < math::kCdfSeriesTerms);
  // phi(t) (portable exp: 1 ulp) over the fraction (0.5 ulp) and their rounding.
  CHECK(worst_tail <= 3 * 0x1p-52);
  CHECK(worst_tail < worst_old_tail);
}

TEST_CASE("the inverse normal CDF and the truncated normal's sample give the bits of their branching forms") {
  std::vector<double> ps = arguments(0.0, 1.0, 200000, 50000, 4);
  for (int k = 1; k <= 300; ++k) {
    ps.push_back(std::pow(10.0, -k));
    ps.push_back(1.0 - std::pow(10.0, -k / 20.0));
  }
  for (const double p : {-0.1, 1.1, 0.0, 1.0, kNaN, kInf, -kInf, 0x1p-1074, 1.0 - 0x1p-53, 0.02425, 1.0 - 0.02425}) ps.push_back(p);
  for (const double p : ps) {
    INFO("p = " << p);
    REQUIRE(same_bits(math::inverse_normal_cdf<math::Portable>(p), early_exit::inverse_normal_cdf(p)));
  }
  // Both sides (alpha > 0: mu below the range), narrow and wide sigma, the actors' ranges.
  Rng rng(5);
  for (int i = 0; i < 100000; ++i) {
    const double lo = i % 2 == 0 ? 0.0 : -1.0, hi = i % 2 == 0 ? 3.2 : 1.0;
    const double sigma = std::exp(rng.uniform(-5.0, 1.0));
    const double mu = rng.uniform(lo - 4.0, hi + 4.0);
    const double u = rng.uniform_open();
    INFO("mu " << mu << " sigma " << sigma << " u " << u);
    const lander::fw::TruncatedNormal<math::Portable> tn(mu, sigma, lo, hi, true);
    REQUIRE(same_bits(tn.sample(u), early_exit::truncated_sample(mu, sigma, lo, hi, u)));
  }
}

TEST_CASE("the portable functions agree with libm") {
  constexpr double kUlp = 0x1p-52;
  double worst_exp = 0, worst_log = 0, worst_cdf = 0, worst_inverse = 0;
  for (const double x : arguments(-700.0, 700.0, 100000, 50000, 6)) {
    worst_exp = std::max(worst_exp, std::abs(math::exp(x) - std::exp(x)) / std::exp(x));
  }
  for (const double x : arguments(1e-300, 1e6, 100000, 0, 0)) {
    worst_log = std::max(worst_log, std::abs(math::log(x) - std::log(x)) / std::max(1.0, std::abs(std::log(x))));
  }
  for (const double x : arguments(-37.0, 8.0, 100000, 50000, 7)) {
    // Against long double; the double -x^2/2 that phi is computed at is off by up to x^2 2^-53.
    const double ref = static_cast<double>(0.5L * std::erfc(-static_cast<long double>(x) / std::sqrt(2.0L)));
    // The series' 1/2 + sum phi cancels for x < 0: there the error is absolute (an ulp of 1/2).
    const double error = std::abs(math::normal_cdf(x) - ref);
    worst_cdf = std::max(worst_cdf, x < -3.0 ? error / ref / (4.0 + x * x) : error);
  }
  for (const double p : arguments(1e-12, 1.0 - 1e-12, 100000, 0, 0)) {
    const double x = math::inverse_normal_cdf<math::Portable>(p);
    const long double lx = x, root2 = std::sqrt(2.0L);
    const double back = static_cast<double>(x <= 0 ? 0.5L * std::erfc(-lx / root2) : 1.0L - 0.5L * std::erfc(lx / root2));
    worst_inverse = std::max(worst_inverse, std::abs(back - p) / std::min(p, 1.0 - p));
  }
  INFO("relative errors: exp " << worst_exp << " log " << worst_log << " cdf " << worst_cdf << " inverse "
                               << worst_inverse);
  CHECK(worst_exp <= 4 * kUlp);
  CHECK(worst_log <= 4 * kUlp);
  CHECK(worst_cdf <= 4 * kUlp);  // below -3 relative, over (4 + x^2); elsewhere absolute
  CHECK(worst_inverse <= 1e-10);
  // The special values.
  CHECK(std::isnan(math::exp(kNaN)));
  CHECK(math::exp(kInf) == kInf);
  CHECK(math::exp(-kInf) == 0.0);
  CHECK(math::exp(710.0) == kInf);
  CHECK(math::exp(-746.0) == 0.0);
  CHECK(math::exp(-745.0) > 0.0);  // the smallest subnormals
  CHECK(math::log(0.0) == -kInf);
  CHECK(math::log(-0.0) == -kInf);
  CHECK(std::isnan(math::log(-1.0)));
  CHECK(std::isnan(math::log(kNaN)));
  CHECK(math::log(kInf) == kInf);
  CHECK(math::log(0x1p-1074) == Approx(std::log(0x1p-1074)).epsilon(1e-15));
  CHECK(std::isnan(math::normal_cdf(kNaN)));
  CHECK(math::normal_cdf(kInf) == 1.0);
  CHECK(math::normal_cdf(-kInf) == 0.0);
  CHECK(math::normal_cdf(0.0) == 0.5);
  CHECK(math::inverse_normal_cdf<math::Portable>(0.0) == -kInf);
  CHECK(math::inverse_normal_cdf<math::Portable>(1.0) == kInf);
  CHECK(math::inverse_normal_cdf<math::Portable>(0.5) == 0.0);
  CHECK(std::isnan(math::inverse_normal_cdf<math::Portable>(-0.1)));
  CHECK(std::isnan(math::inverse_normal_cdf<math::Portable>(1.1)));
  CHECK(std::isnan(math::inverse_normal_cdf<math::Portable>(kNaN)));
}

// Distance in units in the last place between two finite doubles of the same sign, or 0 and a tiny.
std::int64_t ulps_apart(double a, double b) {
  const auto ordered = [](double v) {
    const auto bits = std::bit_cast<std::int64_t>(v);
    return bits < 0 ? std::numeric_limits<std::int64_t>::min() - bits : bits;
  };
  const std::int64_t d = ordered(a) - ordered(b);
  return d < 0 ? -d : d;
}

TEST_CASE("the portable sin, cos and log10 agree with libm within 2 ulp") {
  std::int64_t worst_sin = 0, worst_cos = 0, worst_log10 = 0;
  double at_sin = 0, at_cos = 0, at_log10 = 0;
  // The simulator's attitudes (|theta| < 3e4 in 600 s), and far beyond, to the reduction's limit.
  for (const double range : {1.0, 3.2, 100.0, 3e4, 1e6, math::kTrigLimit}) {
    for (const double x : arguments(-range, range, 20000, 20000, 11)) {
      const std::int64_t s = ulps_apart(math::sin(x), std::sin(x)), c = ulps_apart(math::cos(x), std::cos(x));
      if (s > worst_sin) worst_sin = s, at_sin = x;
      if (c > worst_cos) worst_cos = c, at_cos = x;
    }
  }
  // The impact penalty's log10(1 + b): b mostly small, where log(x) / ln 10 was 5 ulp off; and
  // across every binade, subnormals included.
  for (const double b : {1e-12, 1e-6, 1e-3, 0.5, 10.0, 1e6}) {
    for (const double x : arguments(1.0, 1.0 + b, 20000, 20000, 12)) {
      const std::int64_t l = ulps_apart(math::log10(x), std::log10(x));
      if (l > worst_log10) worst_log10 = l, at_log10 = x;
    }
  }
  Rng rng(13);
  for (int i = 0; i < 100000; ++i) {
    const double x = std::bit_cast<double>(rng.next() & 0x7FEFFFFFFFFFFFFFULL);  // positive, finite
    const std::int64_t l = ulps_apart(math::log10(x), std::log10(x));
    if (l > worst_log10) worst_log10 = l, at_log10 = x;
  }
  INFO("worst ulps: sin " << worst_sin << " at " << at_sin << ", cos " << worst_cos << " at " << at_cos << ", log10 "
                          << worst_log10 << " at " << at_log10);
  CHECK(worst_sin <= 2);
  CHECK(worst_cos <= 2);
  CHECK(worst_log10 <= 2);
  // Values the sign and the quadrants must get exactly.
  CHECK(math::sin(0.0) == 0.0);
  CHECK(std::signbit(math::sin(-0.0)));
  CHECK(math::cos(0.0) == 1.0);
  CHECK(math::cos(-0.0) == 1.0);
  CHECK(math::sin(math::kPi / 2) == 1.0);
  CHECK(math::sin(-math::kPi / 2) == -1.0);
  CHECK(math::cos(math::kPi) == -1.0);
  CHECK(math::sin(math::kPi / 6) == Approx(0.5).epsilon(1e-15));
  CHECK(math::cos(5 * math::kPi / 6) == Approx(-std::sqrt(3.0) / 2).epsilon(1e-15));
  CHECK(math::log10(1.0) == 0.0);
  CHECK(math::log10(1000.0) == 3.0);
  CHECK(math::log10(1e-300) == -300.0);
  CHECK(math::log10(0x1p-1074) == Approx(std::log10(0x1p-1074)).epsilon(1e-15));
  CHECK(math::log10(0.0) == -kInf);
  CHECK(math::log10(kInf) == kInf);
  CHECK(std::isnan(math::log10(-1.0)));
  CHECK(std::isnan(math::log10(kNaN)));
  // Beyond the reduction's limit, and for NaN and infinities: NaN, never a wrong number.
  for (const double x : {kNaN, kInf, -kInf, 3.4e9, -1e300}) {
    INFO("x = " << x);
    CHECK(std::isnan(math::sin(x)));
    CHECK(std::isnan(math::cos(x)));
  }
  CHECK(!std::isnan(math::sin(math::kTrigLimit)));
  CHECK(!std::isnan(math::cos(-math::kTrigLimit)));
}

TEST_CASE("is_finite and is_nan classify every kind of double by its bits") {
  const auto from_bits = [](std::uint64_t b) { return std::bit_cast<double>(b); };
  const double values[] = {0.0, -0.0, 1.0, -1.0, std::numeric_limits<double>::denorm_min(),
                           -std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::min(),
                           std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(), kInf, -kInf,
                           kNaN, -kNaN, from_bits(0x7FF0000000000001ULL),  // a signalling NaN: low word only
                           from_bits(0x7FF0000100000000ULL),               // high word only
                           from_bits(0xFFFFFFFFFFFFFFFFULL), from_bits(0x7FEFFFFFFFFFFFFFULL),
                           from_bits(0x000FFFFFFFFFFFFFULL)};
  for (const double v : values) {
    INFO(std::bit_cast<std::uint64_t>(v));
    CHECK(math::is_finite(v) == std::isfinite(v));
    CHECK(math::is_nan(v) == std::isnan(v));
  }
  Rng rng(11);
  for (int i = 0; i < 100000; ++i) {
    const double v = from_bits(rng.next());
    CHECK(math::is_finite(v) == std::isfinite(v));
    CHECK(math::is_nan(v) == std::isnan(v));
  }
  static_assert(math::is_finite(1.0) && !math::is_finite(kInf) && math::is_nan(kNaN) && !math::is_nan(kInf));
}


TEST_CASE("the untruncated normal's sample is mu + sigma Phi^-1(u)") {
  // The truncated one is checked against its branching form above; the plain normal (a
  // --no-truncation policy) has only this. A symmetric distribution: a draw on the wrong side of
  // mu would pass any test of its distribution.
  const lander::fw::TruncatedNormal<math::Portable> tn(1.0, 2.0, -10.0, 10.0, false);
  for (const double u : {0.1, 0.5, 0.9, 1e-6}) {
    INFO("u = " << u);
    CHECK(tn.sample(u) == 1.0 + 2.0 * math::inverse_normal_cdf<math::Portable>(u));
  }
  CHECK(tn.sample(0.1) < 1.0);
  CHECK(tn.sample(0.9) > 1.0);
}
