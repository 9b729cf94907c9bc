#include "lander/learn/stats.hpp"

#include <cmath>
#include <limits>

namespace lander::learn {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Continued fraction of I_x(a, b) (modified Lentz), converging fast for x < (a + 1) / (a + b + 2).
double beta_continued_fraction(double a, double b, double x) {
  constexpr double tiny = 1e-300;
  constexpr double eps = 1e-15;
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0;
  double d = 1.0 - qab * x / qap;
  if (std::fabs(d) < tiny) d = tiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= 10000; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
    d = 1.0 + aa * d;
    if (std::fabs(d) < tiny) d = tiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < tiny) c = tiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
    d = 1.0 + aa * d;
    if (std::fabs(d) < tiny) d = tiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1.0) < eps) break;
  }
  return h;
}
}  // namespace

MeanSe mean_se(std::span<const double> x) {
  MeanSe r;
  r.n = x.size();
  if (x.empty()) {
    r.mean = r.sd = r.se = kNaN;
    return r;
  }
  double sum = 0.0;
  for (double v : x) sum += v;
  r.mean = sum / static_cast<double>(x.size());
  double ss = 0.0;
  for (double v : x) ss += (v - r.mean) * (v - r.mean);
  r.sd = std::sqrt(ss / static_cast<double>(x.size()));
  r.se = r.sd / std::sqrt(static_cast<double>(x.size()));
  return r;
}

double sample_variance(std::span<const double> x) {
  if (x.size() < 2) return kNaN;
  const MeanSe m = mean_se(x);
  const double n = static_cast<double>(x.size());
  return m.sd * m.sd * n / (n - 1.0);
}

double regularized_incomplete_beta(double a, double b, double x) {
  if (!(a > 0.0) || !(b > 0.0) || !(x >= 0.0 && x <= 1.0) || !std::isfinite(a) || !std::isfinite(b)) return kNaN;
  if (x == 0.0) return 0.0;
  if (x == 1.0) return 1.0;
  // Prefactor x^a (1-x)^b / (a B(a, b)), in logarithms so large a, b do not overflow.
  const double log_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  const double front = std::exp(log_front);
  // The symmetry I_x(a, b) = 1 - I_{1-x}(b, a) keeps the continued fraction in its fast region.
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_continued_fraction(a, b, x) / a;
  return 1.0 - front * beta_continued_fraction(b, a, 1.0 - x) / b;
}

double student_t_cdf(double t, double dof) {
  if (std::isnan(t) || !(dof > 0.0)) return kNaN;
  if (std::isinf(t)) return t > 0 ? 1.0 : 0.0;
  // P(|T| > |t|) = I_{dof / (dof + t^2)}(dof / 2, 1 / 2).
  const double tail = 0.5 * regularized_incomplete_beta(0.5 * dof, 0.5, dof / (dof + t * t));
  return t > 0 ? 1.0 - tail : tail;
}

double student_t_two_sided_p(double t, double dof) {
  if (std::isnan(t) || !(dof > 0.0)) return kNaN;
  if (std::isinf(t)) return 0.0;
  return regularized_incomplete_beta(0.5 * dof, 0.5, dof / (dof + t * t));
}

Welch welch_t_test(std::span<const double> a, std::span<const double> b) {
  Welch w;
  // The difference of the means needs one value a side; the test needs two (a variance).
  w.difference = a.empty() || b.empty() ? kNaN : mean_se(a).mean - mean_se(b).mean;
  if (a.size() < 2 || b.size() < 2) {
    w.t = w.dof = w.p = kNaN;
    return w;
  }
  const double ma = mean_se(a).mean, mb = mean_se(b).mean;
  const double qa = sample_variance(a) / static_cast<double>(a.size());
  const double qb = sample_variance(b) / static_cast<double>(b.size());
  w.difference = ma - mb;
  const double q = qa + qb;
  // A variance that overflowed (values beyond about 1e154) would make t 0: no test rather than a wrong one.
  if (!std::isfinite(q)) {
    w.t = w.dof = w.p = kNaN;
    return w;
  }
  if (!(q > 0.0)) {
    w.dof = kNaN;
    if (w.difference == 0.0) {
      w.t = 0.0;
      w.p = 1.0;
    } else {
      w.t = w.difference > 0 ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity();
      w.p = 0.0;
    }
    return w;
  }
  w.t = w.difference / std::sqrt(q);
  // Welch-Satterthwaite q^2 / (qa^2/(na-1) + qb^2/(nb-1)), in the shares qa/q and qb/q (one of them
  // at least 1/2), so that squares of spreads below 1e-154 cannot underflow to 0/0.
  const double sa = qa / q, sb = qb / q;
  w.dof = 1.0 / (sa * sa / static_cast<double>(a.size() - 1) + sb * sb / static_cast<double>(b.size() - 1));
  w.p = student_t_two_sided_p(w.t, w.dof);
  return w;
}

}  // namespace lander::learn
