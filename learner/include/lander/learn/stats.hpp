// The statistics of the experiment reports (SPEC 5): mean and standard error over runs, and Welch's
// unequal-variance t-test with its two-sided p-value from a Student t distribution computed here (the
// regularised incomplete beta function by its continued fraction; no dependency).
#pragma once
#include <cstddef>
#include <span>

namespace lander::learn {

struct MeanSe {
  std::size_t n = 0;
  double mean = 0.0;
  double sd = 0.0;  // ddof = 0, as SPEC 5 defines the figures' standard error
  double se = 0.0;  // sd / sqrt(n)
};
// Two passes (mean, then squared deviations), so large means cost no precision. n = 0 gives NaNs.
MeanSe mean_se(std::span<const double> x);
// Unbiased sample variance (ddof = 1), NaN for n < 2.
double sample_variance(std::span<const double> x);

// I_x(a, b) for a, b > 0 and x in [0, 1] (NaN otherwise); relative accuracy about 1e-14.
double regularized_incomplete_beta(double a, double b, double x);
// P(T <= t) for Student's t with dof > 0 degrees of freedom (dof may be fractional).
double student_t_cdf(double t, double dof);
// P(|T| >= |t|).
double student_t_two_sided_p(double t, double dof);

struct Welch {
  double difference = 0.0;  // mean(a) - mean(b)
  double t = 0.0;           // difference / sqrt(var_a / n_a + var_b / n_b), ddof = 1 variances
  double dof = 0.0;         // Welch-Satterthwaite
  double p = 1.0;           // two-sided
};
// Needs n >= 2 in both samples (NaNs otherwise). Two samples without any spread give t = +-inf and
// p = 0 when their means differ, t = 0 and p = 1 when they do not (dof is then NaN). A variance that
// overflows gives NaN for t, dof and p.
Welch welch_t_test(std::span<const double> a, std::span<const double> b);

}  // namespace lander::learn
