// Samplers over the project's generator, and the truncated normal of the AC-S actors (SPEC 4),
// written once over a math policy M (exp, log, sqrt, pdf, cdf): math::Portable where bits must not
// depend on the platform, a libm flavour in the learner's hot path.
#pragma once
#include "lander/fw/math.hpp"
#include "lander/fw/rng.hpp"

namespace lander::fw {

// The normal N(mu, sigma) truncated to [lo, hi]: what the actor needs of it, at one (mu, sigma).
template <class M>
struct TruncatedNormal {
  double mu, sigma, lo, hi;
  bool truncated;  // false: the plain normal (the environment clips)
  double alpha, beta;  // standardised bounds
  bool upper;      // alpha > 0: the distribution is worked in its mirror image (lower tails)
  double start;    // Phi(alpha), or Phi(-beta) when upper: where the inverse-CDF sample starts
  double mass;     // Z = Phi(beta) - Phi(alpha)
  double g_mu;     // (phi(beta) - phi(alpha)) / Z
  double g_sigma;  // (beta phi(beta) - alpha phi(alpha)) / Z, 0 if not finite

  // One path for every (mu, sigma) (the controller's stochastic step, SPEC 6): the side is selected,
  // not branched on. (Whether the policy is truncated is its configuration, not an input.)
  TruncatedNormal(double mu_, double sigma_, double lo_, double hi_, bool truncated_)
      : mu(mu_), sigma(sigma_), lo(lo_), hi(hi_), truncated(truncated_), alpha(0), beta(0), upper(false),
        start(0), mass(1), g_mu(0), g_sigma(0) {
    if (!truncated) return;
    alpha = (lo - mu) / sigma;
    beta = (hi - mu) / sigma;
    // Differences of Phi lose digits near 1: use the lower tail of whichever side is closer.
    upper = alpha > 0.0;
    start = M::cdf(math::select(upper, -beta, alpha));
    mass = M::cdf(math::select(upper, -alpha, beta)) - start;
    const double pa = M::pdf(alpha);
    const double pb = M::pdf(beta);
    g_mu = (pb - pa) / mass;
    g_sigma = (beta * pb - alpha * pa) / mass;
    g_sigma = math::select(math::is_finite(g_sigma), g_sigma, 0.0);
    g_mu = math::select(math::is_finite(g_mu), g_mu, 0.0);
  }

  // Variance of the distribution: sigma^2 (1 - g_sigma - g_mu^2).
  double variance() const { return sigma * sigma * (1.0 - g_sigma - g_mu * g_mu); }

  // d ln pi / d mu at action a.
  double dlog_dmu(double a) const { return ((a - mu) / sigma + g_mu) / sigma; }
  // d ln pi / d sigma at action a.
  double dlog_dsigma(double a) const {
    const double z = (a - mu) / sigma;
    return (z * z - 1.0 + g_sigma) / sigma;
  }

  // Inverse-CDF sample from one uniform u in (0, 1); when upper, the mirror image's sample mirrored
  // back (mu + (-sigma) z is mu - sigma z exactly).
  double sample(double u) const {
    if (!truncated) return mu + sigma * math::inverse_normal_cdf<M>(u);
    const double a = mu + math::select(upper, -sigma, sigma) * math::inverse_normal_cdf<M>(start + u * mass);
    return math::select(a < lo, lo, math::select(a > hi, hi, a));
  }
};

}  // namespace lander::fw
