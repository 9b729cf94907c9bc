// The learner (SPEC 4): policy gradients, variance, sampler, initial values, the trace queue against
// a dense trace, learning, determinism, checkpoints and bad input.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numeric>
#include <random>
#include <thread>

#include "lander/fw/fnv.hpp"
#include "lander/learn/files.hpp"
#include "lander/learn/imitate.hpp"
#include "lander/learn/rescue.hpp"
#include "lander/sim/baseline.hpp"
#include "lander/learn/trainer.hpp"

using namespace lander;
using namespace lander::learn;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {

// ln pi(a | mu, sigma) of the (truncated) normal, straight from its definition.
double log_density(double a, double mu, double sigma, double lo, double hi, bool truncated) {
  const double z = (a - mu) / sigma;
  double l = -std::log(sigma) - 0.5 * z * z - 0.5 * std::log(2 * M_PI);
  if (truncated) l -= std::log(HostMath::cdf((hi - mu) / sigma) - HostMath::cdf((lo - mu) / sigma));
  return l;
}

std::filesystem::path temp_dir(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() / ("lander-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  return p;
}

// One rounding to f32 moves a value by at most this fraction of it (the table's weights are f32).
constexpr double kF32Rounding = 0x1p-24;

// The paper's tile coder on a 2^20 table, where agents defer their writes, and two fresh tables.
struct PaperTables {
  static fw::TileCoderConfig config() {
    fw::TileCoderConfig c = fw::kPaperConfig;
    c.hash_bits = 20;
    return c;
  }
  const TileCoder coder{config()};
  const AgentOptions opt{};
  ParameterTable ta{coder.layout().table_size, coder.weights().sum, opt};
  ParameterTable tb{coder.layout().table_size, coder.weights().sum, opt};
};

TrainOptions small_options(std::uint64_t episodes) {
  TrainOptions o;
  o.episodes = episodes;
  o.seed = 7;
  o.coder.hash_bits = 16;  // small table: fast checkpoints in tests
  o.checkpoint_every = episodes;
  return o;
}

}  // namespace

TEST_CASE("sigma(s0) = sigma0 and the bounds of SPEC 4") {
  const ActorBounds t = thrust_bounds(), r = rcs_bounds();
  CHECK_THAT(t.sigma(t.s0()), WithinRel(t.sigma0, 1e-14));
  CHECK_THAT(r.sigma(r.s0()), WithinRel(r.sigma0, 1e-14));
  CHECK_THAT(t.s0(), WithinAbs(-1.5562, 1e-4));
  CHECK_THAT(r.s0(), WithinAbs(-1.8171, 1e-4));
  CHECK(t.a_max == sim::constants::kThrustMax);
  CHECK(t.sigma_min == t.a_max / 64);
  CHECK(r.sigma_max == r.a_max);
  CHECK(t.mu0 == 0.5);
}

TEST_CASE("a new table gives v0, mu0 and sigma0 at every state") {
  const TileCoder coder(fw::kPaperConfig);
  const AgentOptions opt;
  ParameterTable table(coder.layout().table_size, coder.weights().sum, opt);
  const auto init = ParameterTable::initial_row(coder.weights().sum, opt);
  CHECK_THAT(init[kCritic], WithinAbs(0.0415622, 1e-7));
  CHECK_THAT(init[kThrustMu], WithinAbs(0.0207811, 1e-7));
  Agent<PlainAccess> agent(coder, table.data(), opt, 1);
  fw::Rng rng(4);
  std::vector<std::uint32_t> idx(coder.active());
  for (int i = 0; i < 200; ++i) {
    const fw::Observation o{rng.uniform(0, 40), rng.uniform(0, 25), rng.uniform(-9, 9), rng.uniform(-9, 9),
                            rng.uniform(-7, 7), rng.uniform(-2, 2)};
    coder.encode(o, idx.data());
    const auto v = agent.values(idx.data());
    // Every row holds v0 / sum(w) rounded to f32: the weighted sum is off by at most v0 2^-24.
    CHECK_THAT(v[kCritic], WithinAbs(1.0, 1.0 * kF32Rounding + 1e-14));
    CHECK_THAT(v[kThrustMu], WithinAbs(0.5, 0.5 * kF32Rounding + 1e-14));
    CHECK(v[kRcsMu] == 0.0);
    CHECK_THAT(v[kThrustS], WithinAbs(thrust_bounds().s0(), std::abs(thrust_bounds().s0()) * kF32Rounding + 1e-14));
    CHECK_THAT(v[kRcsS], WithinAbs(rcs_bounds().s0(), std::abs(rcs_bounds().s0()) * kF32Rounding + 1e-14));
    CHECK_THAT(thrust_bounds().sigma(v[kThrustS]), WithinRel(thrust_bounds().sigma0, 1e-7));
    CHECK_THAT(rcs_bounds().sigma(v[kRcsS]), WithinRel(rcs_bounds().sigma0, 1e-7));
  }
}

TEST_CASE("d ln pi / d mu and d ln pi / d s match finite differences") {
  const ActorBounds b = thrust_bounds();
  fw::Rng rng(9);
  for (bool truncated : {true, false}) {
    for (int i = 0; i < 300; ++i) {
      const double s = rng.uniform(-4.0, 4.0);
      const double sigma = b.sigma(s);
      // mu anywhere the clamp allows, including far outside the action range.
      const double mu = rng.uniform(b.a_min - 3 * sigma, b.a_max + 3 * sigma);
      const double a = rng.uniform(b.a_min, b.a_max);
      const ActorGradient g = actor_gradient(b, {mu, sigma}, a, truncated);
      const double h = 1e-6;
      const double dmu = (log_density(a, mu + h, sigma, b.a_min, b.a_max, truncated) -
                          log_density(a, mu - h, sigma, b.a_min, b.a_max, truncated)) / (2 * h);
      const double ds = (log_density(a, mu, b.sigma(s + h), b.a_min, b.a_max, truncated) -
                         log_density(a, mu, b.sigma(s - h), b.a_min, b.a_max, truncated)) / (2 * h);
      INFO("truncated " << truncated << " mu " << mu << " sigma " << sigma << " a " << a);
      CHECK_THAT(g.dlog_dmu, WithinAbs(dmu, 1e-5 * (1 + std::abs(dmu))));
      CHECK_THAT(g.dlog_ds, WithinAbs(ds, 1e-5 * (1 + std::abs(ds))));
    }
  }
  // Untruncated: the plain normal's formulas.
  const ActorGradient plain = actor_gradient(b, {1.0, 0.5}, 1.4, false);
  CHECK_THAT(plain.variance, WithinRel(0.25, 1e-15));
  CHECK_THAT(plain.dlog_dmu, WithinRel(0.4 / 0.25, 1e-12));
}

TEST_CASE("the truncated normal's variance matches numerical integration") {
  const ActorBounds b = rcs_bounds();
  fw::Rng rng(10);
  for (int i = 0; i < 60; ++i) {
    const double sigma = b.sigma(rng.uniform(-4, 4));
    const double mu = rng.uniform(b.a_min - 3 * sigma, b.a_max + 3 * sigma);
    // Simpson's rule for the mean and variance of the renormalised density on [a_min, a_max].
    const int n = 20000;
    const double w = (b.a_max - b.a_min) / n;
    double m0 = 0, m1 = 0, m2 = 0;
    for (int k = 0; k <= n; ++k) {
      const double a = b.a_min + k * w;
      const double c = (k == 0 || k == n) ? 1 : (k % 2 ? 4 : 2);
      const double f = std::exp(-0.5 * std::pow((a - mu) / sigma, 2));
      m0 += c * f;
      m1 += c * f * a;
      m2 += c * f * a * a;
    }
    const double mean = m1 / m0;
    const double var = m2 / m0 - mean * mean;
    const ActorGradient g = actor_gradient(b, {mu, sigma}, 0.0, true);
    INFO("mu " << mu << " sigma " << sigma);
    CHECK_THAT(g.variance, WithinRel(var, 1e-6));
  }
}

TEST_CASE("the sampler follows the truncated normal density (chi-square, fixed seed)") {
  const ActorBounds b = thrust_bounds();
  struct Case {
    double mu, sigma;
  };
  // Inside the range, near a bound, and clamped 3 sigma beyond each bound.
  const Case cases[] = {{2.0, 0.8}, {0.2, 0.5}, {b.a_max + 3 * 0.3, 0.3}, {b.a_min - 3 * 0.1, 0.1}};
  fw::Rng rng(12345);
  for (const Case& c : cases) {
    const fw::TruncatedNormal<HostMath> tn(c.mu, c.sigma, b.a_min, b.a_max, true);
    const int bins = 40, draws = 200000;
    std::vector<int> count(bins, 0);
    for (int i = 0; i < draws; ++i) {
      const double a = tn.sample(rng.uniform_open());
      REQUIRE(a >= b.a_min);
      REQUIRE(a <= b.a_max);
      count[static_cast<std::size_t>(std::min(bins - 1, static_cast<int>((a - b.a_min) / (b.a_max - b.a_min) * bins)))]++;
    }
    double chi2 = 0;
    int dof = 0;
    for (int k = 0; k < bins; ++k) {
      const double lo = b.a_min + k * (b.a_max - b.a_min) / bins, hi = lo + (b.a_max - b.a_min) / bins;
      const double p = (HostMath::cdf((hi - c.mu) / c.sigma) - HostMath::cdf((lo - c.mu) / c.sigma)) / tn.mass;
      const double expected = p * draws;
      if (expected < 5) continue;
      chi2 += (count[static_cast<std::size_t>(k)] - expected) * (count[static_cast<std::size_t>(k)] - expected) / expected;
      ++dof;
    }
    INFO("mu " << c.mu << " sigma " << c.sigma << " chi2 " << chi2 << " dof " << dof);
    // 99.9th percentile of chi-square: dof + 3.1 sqrt(2 dof) + 10 is a generous bound for dof <= 40.
    CHECK(chi2 < dof + 3.1 * std::sqrt(2.0 * dof) + 10);
  }
}

TEST_CASE("the queue update equals a dense accumulating trace truncated at L") {
  fw::TileCoderConfig cfg = fw::kPaperConfig;
  cfg.subset_sizes = fw::subset_bits({1, 2});  // 252 features, table of 9,976 rows, no hashing
  cfg.lambda = 0.8;
  cfg.gamma = 0.9;
  const TileCoder coder(cfg);
  const std::uint32_t n = coder.layout().table_size;
  const std::uint32_t L = static_cast<std::uint32_t>(coder.layout().trace_capacity);
  const double decay = cfg.gamma * cfg.lambda;
  REQUIRE(L == static_cast<std::uint32_t>(std::ceil(std::log(0.05) / std::log(decay))));
  TraceQueue queue(coder.layout(), coder.weights());
  std::vector<ParamRow> table(n);
  std::vector<std::array<double, kParamCount>> dense(n);
  for (auto& r : table) std::fill(std::begin(r.p), std::end(r.p), 0.0);
  const std::vector<double> fweight = coder.feature_weights();
  struct Past {
    std::vector<std::uint32_t> idx;
    std::array<double, kParamCount> scale;
  };
  std::vector<Past> history;
  fw::Rng rng(77);
  for (int step = 0; step < 60; ++step) {
    Past p;
    p.idx.resize(coder.active());
    coder.encode({rng.uniform(0, 30), rng.uniform(0, 20), rng.uniform(-8, 8), rng.uniform(-8, 8), rng.uniform(-3, 3),
                  rng.uniform(-1.5, 1.5)},
                 p.idx.data());
    p.scale = {1.0, rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2)};
    history.push_back(p);
    queue.push(p.idx.data(), {p.scale[1], p.scale[2], p.scale[3], p.scale[4]});
    const double g[3] = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    queue.apply<PlainAccess>(table.data(), g[0], g[1], g[2]);
    // Dense oracle: e = sum_{k < L} decay^k scale_k phi_k, w += g e.
    std::vector<std::array<double, kParamCount>> e(n, std::array<double, kParamCount>{});
    double dk = 1.0;
    for (std::uint32_t k = 0; k < L && k < history.size(); ++k, dk *= decay) {
      const Past& h = history[history.size() - 1 - k];
      for (std::size_t j = 0; j < h.idx.size(); ++j)
        for (int o = 0; o < kParamCount; ++o) e[h.idx[j]][static_cast<std::size_t>(o)] += dk * h.scale[static_cast<std::size_t>(o)] * fweight[j];
    }
    const double go[kParamCount] = {g[0], g[1], g[1], g[2], g[2]};
    for (std::uint32_t i = 0; i < n; ++i)
      for (int o = 0; o < kParamCount; ++o) dense[i][static_cast<std::size_t>(o)] += go[o] * e[i][static_cast<std::size_t>(o)];
  }
  double worst = 0, largest = 0;
  for (std::uint32_t i = 0; i < n; ++i)
    for (int o = 0; o < kParamCount; ++o) {
      worst = std::max(worst, std::abs(table[i].p[o] - dense[i][static_cast<std::size_t>(o)]));
      largest = std::max(largest, std::abs(dense[i][static_cast<std::size_t>(o)]));
    }
  // The table is f32: every row write rounds by at most 2^-24 of the value, and a row is written
  // at most L times per update (once per entry; the run merging writes fewer).
  INFO("worst " << worst << " largest " << largest);
  CHECK(worst < 60.0 * L * kF32Rounding * largest);
  CHECK(queue.size() == L);
  // The run-merging order against the plain entry-by-entry order, on the same queue.
  std::vector<ParamRow> a(n), b(n);
  for (std::uint32_t i = 0; i < n; ++i)
    for (int o = 0; o < kParamCount; ++o) a[i].p[o] = b[i].p[o] = static_cast<Weight>(0.01 * o);
  queue.apply<PlainAccess>(a.data(), 0.3, -0.2, 0.1);
  queue.apply_reference<PlainAccess>(b.data(), 0.3, -0.2, 0.1);
  double diff = 0, top = 0;
  for (std::uint32_t i = 0; i < n; ++i)
    for (int o = 0; o < kParamCount; ++o) {
      diff = std::max(diff, std::abs(static_cast<double>(a[i].p[o]) - b[i].p[o]));
      top = std::max(top, std::abs(static_cast<double>(b[i].p[o])));
    }
  // The merged order rounds a run's sum once, the plain order each entry's term: L roundings.
  CHECK(diff <= L * kF32Rounding * top);
  // The Hogwild workers' access (on x86-64 four weights at a time by SSE, elsewhere and under
  // TSan by atomics) writes and reads exactly what the plain access does.
  std::vector<ParamRow> c(n);
  for (std::uint32_t i = 0; i < n; ++i)
    for (int o = 0; o < kParamCount; ++o) c[i].p[o] = static_cast<Weight>(0.01 * o);
  queue.apply<SharedAccess>(c.data(), 0.3, -0.2, 0.1);
  std::uint32_t unequal_writes = 0, unequal_reads = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    unequal_writes += std::memcmp(a[i].p, c[i].p, sizeof a[i].p) != 0;
    unequal_reads += SharedAccess::load_row(c[i]) != PlainAccess::load_row(a[i]);
  }
  CHECK(unequal_writes == 0);
  CHECK(unequal_reads == 0);
  // An empty queue (a cleared trace) updates nothing, in either order.
  queue.clear();
  const std::vector<ParamRow> before = a;
  queue.apply<PlainAccess>(a.data(), 0.3, -0.2, 0.1);
  queue.apply_reference<PlainAccess>(a.data(), 0.3, -0.2, 0.1);
  queue.apply<SharedAccess>(a.data(), 0.3, -0.2, 0.1);
  CHECK(std::memcmp(a.data(), before.data(), n * sizeof(ParamRow)) == 0);
}

TEST_CASE("one worker: the same seed gives a bit-identical log, and it learns") {
  TrainOptions o = small_options(2500);
  o.coder.hash_bits = 20;
  Trainer a(o), b(o);
  a.run_until(o.episodes);
  b.run_until(o.episodes);
  REQUIRE(a.records().size() == 2500);
  for (std::size_t i = 0; i < a.records().size(); ++i) {
    REQUIRE(a.records()[i].ret == b.records()[i].ret);
    REQUIRE(a.records()[i].decisions == b.records()[i].decisions);
  }
  CHECK(std::memcmp(a.table().data(), b.table().data(), sizeof(ParamRow) * a.table().size()) == 0);
  o.seed = 8;
  Trainer c(o);
  c.run_until(10);
  CHECK(c.records()[0].ret != a.records()[0].ret);
}

TEST_CASE("a portable-math Trainer uses that library while it lives, and learns the same bits on every machine") {
  using lander::sim::MathLibrary;
  REQUIRE(lander::sim::math_library_in_use() == MathLibrary::libm);
  TrainOptions o;
  o.episodes = 300;
  o.seed = 3;
  o.math = MathLibrary::portable;
  lander::fw::Fnv1a64 digest;
  {
    Trainer t(o);
    CHECK(lander::sim::math_library_in_use() == MathLibrary::portable);
    t.run_until(o.episodes, [&](std::uint64_t n, const EpisodeRecord& r) {
      for (const char c : episode_row(n, r)) digest.byte(static_cast<std::uint8_t>(c));
    });
  }
  CHECK(lander::sim::math_library_in_use() == MathLibrary::libm);
  {
    // Two of one library may live at once, destroyed in any order; one of the other may not.
    o.episodes = 1;
    auto first = std::make_unique<Trainer>(o);
    auto second = std::make_unique<Trainer>(o);
    TrainOptions libm = o;
    libm.math = MathLibrary::libm;
    CHECK_THROWS_WITH(Trainer(libm), Catch::Contains("a Trainer of libm cannot live beside it"));
    first.reset();
    CHECK(lander::sim::math_library_in_use() == MathLibrary::portable);
    second.reset();
    CHECK(lander::sim::math_library_in_use() == MathLibrary::libm);
    const Trainer after(libm);  // none alive: any library
  }
  // Its episodes.csv, computed from +, -, *, / and sqrt alone: any CPU, compiler and C library that
  // rounds as IEEE 754 says gives these bytes. Change the digest only with a change that means to.
  CHECK(digest.h == 0xe4a112457a704978ULL);
}

TEST_CASE("math library scopes made on several threads at once keep one count") {
  // A library user may build Trainers on several threads: each scope's count and check must be one
  // critical section, or a lost update leaves the process in the wrong library (or refuses one).
  using lander::sim::MathLibrary;
  using lander::sim::ScopedMathLibrary;
  REQUIRE(lander::sim::math_library_in_use() == MathLibrary::libm);
  {
    const ScopedMathLibrary held(MathLibrary::portable);  // so no thread's scope is ever the last
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
      threads.emplace_back([] {
        for (int i = 0; i < 20000; ++i) {
          const ScopedMathLibrary scope(MathLibrary::portable);
        }
      });
    for (std::thread& t : threads) t.join();
    CHECK(lander::sim::math_library_in_use() == MathLibrary::portable);
    CHECK_THROWS_WITH(ScopedMathLibrary(MathLibrary::libm), Catch::Contains("cannot live beside it"));
  }
  CHECK(lander::sim::math_library_in_use() == MathLibrary::libm);
  const ScopedMathLibrary after(MathLibrary::libm);  // the count is back to none
}

TEST_CASE("the AVX2 loops learn bit for bit what the baseline loops learn") {
  TrainOptions o = small_options(2000);
  o.coder.hash_bits = 20;  // deferred writes: enter(), the plain writes and reads all run
  const Simd before = simd();
  set_simd(Simd::baseline);
  Trainer base(o);
  set_simd(Simd::avx2);
  const bool avx2 = simd() == Simd::avx2;
  Trainer fast(o);
  set_simd(before);
  if (!avx2) WARN("this CPU has no AVX2: both trainers run the baseline loops");
  base.run_until(o.episodes);
  fast.run_until(o.episodes);
  for (std::size_t i = 0; i < base.records().size(); ++i) {
    REQUIRE(base.records()[i].ret == fast.records()[i].ret);
    REQUIRE(base.records()[i].decisions == fast.records()[i].decisions);
  }
  CHECK(std::memcmp(base.table().data(), fast.table().data(), sizeof(ParamRow) * base.table().size()) == 0);
  // The Hogwild access (its re-reads and SSE or VEX moves), with one agent alone on a table: the
  // same episodes again.
  PaperTables tables;
  auto& [coder, opt, ta, tb] = tables;
  set_simd(Simd::baseline);
  Agent<SharedAccess> a(coder, ta.data(), opt, 5);
  set_simd(Simd::avx2);
  Agent<SharedAccess> b(coder, tb.data(), opt, 5);
  set_simd(before);
  REQUIRE(a.scheme() == Agent<SharedAccess>::Scheme::deferred);
  sim::Episode ea, eb;
  std::int64_t decisions = 0;
  for (int i = 0; i < 300; ++i) {
    const EpisodeRecord ra = a.run_episode(ea);
    const EpisodeRecord rb = b.run_episode(eb);
    REQUIRE(ra.ret == rb.ret);
    REQUIRE(ra.decisions == rb.decisions);
    decisions += ra.decisions;
  }
  CHECK(decisions > 2000);
  CHECK(std::memcmp(ta.data(), tb.data(), sizeof(ParamRow) * ta.size()) == 0);
}

TEST_CASE("a smoke run learns: returns and landings rise") {
  // Measured over seeds 1-5 with the paper's settings: the first 500 episodes have mean return -1.96
  // to -1.76 and land 30-34 %; episodes 4501-5000 -1.36 to -0.69 and 76-91 %. The smallest gains
  // seen were +0.47 in return and +0.42 in landing rate; the margins below are half of those.
  TrainOptions o;
  o.episodes = 5000;
  o.seed = 1;
  Trainer t(o);
  t.run_until(o.episodes);
  auto window = [&](std::size_t from) {
    double ret = 0, landed = 0;
    for (std::size_t i = from; i < from + 500; ++i) {
      ret += t.records()[i].ret;
      landed += t.records()[i].outcome == sim::Outcome::landed;
    }
    return std::pair<double, double>{ret / 500, landed / 500};
  };
  const auto [r0, l0] = window(0);
  const auto [r1, l1] = window(4500);
  INFO("first 500: " << r0 << " / " << l0 << "   last 500: " << r1 << " / " << l1);
  CHECK(r1 - r0 > 0.23);
  CHECK(l1 - l0 > 0.21);
}

TEST_CASE("several workers share the table and learn") {
  TrainOptions o;
  o.episodes = 5000;
  o.workers = 2;
  Trainer t(o);
  t.run_until(o.episodes);
  REQUIRE(t.records().size() == 5000);
  double early = 0, late = 0;
  for (std::size_t i = 0; i < 1000; ++i) {
    early += t.records()[i].outcome == sim::Outcome::landed;
    late += t.records()[4000 + i].outcome == sim::Outcome::landed;
  }
  // Hogwild is not reproducible, so the margin is set against the null of no learning: landings of
  // two 1,000-episode windows at the early rate (~35 %) differ by sd ~21, and 100 is ~5 sd.
  // Measured gain: 327-551 over 18 runs (12 release, 6 ASan two at a time). Windows of 500 with a
  // margin of 95 failed once under ASan in CI-like load (73: 158 early, 231 late landings).
  INFO("landings, first 1000 " << early << ", episodes 4001-5000 " << late);
  CHECK(late - early > 100);
}

TEST_CASE("two Hogwild workers: each episode logged once, both workers run, the table stays finite") {
  // Short enough for ThreadSanitizer (the tsan preset runs it): two workers' deferred writes,
  // re-reads and run counts on one table, every shared access a relaxed atomic.
  TrainOptions o;
  o.episodes = 1500;
  o.workers = 2;
  Trainer t(o);
  const auto initial_rngs = t.rng_states();
  std::vector<std::uint64_t> numbers;  // the callback runs on the workers' threads, one at a time
  std::uint64_t decisions = 0;
  t.run_until(o.episodes, [&](std::uint64_t n, const EpisodeRecord& r) {
    numbers.push_back(n);
    decisions += static_cast<std::uint64_t>(r.decisions);
  });
  REQUIRE(t.records().size() == 1500);
  std::vector<std::uint64_t> expected(1500);
  std::iota(expected.begin(), expected.end(), 1);
  CHECK(numbers == expected);
  CHECK(t.decisions() == decisions);
  // Episodes longer than the queue: states left the workers' queues and were written mid-episode.
  // (Hogwild runs differ: over eight release runs 173-468 of the 1,500 episodes were longer than
  // the queue, but only 2-17 longer than twice it; a TSan run's longest once had 18 decisions.)
  std::int32_t longest = 0;
  for (const EpisodeRecord& r : t.records()) longest = std::max(longest, r.decisions);
  CHECK(longest > fw::kPaperLayout.trace_capacity);
  const auto rngs = t.rng_states();  // each worker drew: its random stream moved
  const auto moved = [&](std::size_t w) { return std::memcmp(&rngs[w], &initial_rngs[w], sizeof rngs[w]) != 0; };
  CHECK(moved(0));
  CHECK(moved(1));
  const ParamRow* rows = t.table().data();
  std::uint32_t non_finite = 0;
  for (std::uint32_t i = 0; i < t.table().size(); ++i)
    for (const Weight w : rows[i].p) non_finite += std::isfinite(w) ? 0u : 1u;
  CHECK(non_finite == 0);
}

TEST_CASE("a checkpointed and resumed run equals an uninterrupted one") {
  // 2^16 rows: the plain queue update; 2^20: deferred writes, whose run counts share the rows.
  TrainOptions o = small_options(600);
  o.coder.hash_bits = GENERATE(16, 20);
  Trainer whole(o);
  whole.run_until(600);

  const auto dir = temp_dir("ckpt");
  std::filesystem::create_directories(dir);
  Trainer first(o);
  first.run_until(250);
  write_checkpoint(dir / "checkpoint", first, 1234);
  Trainer second(o);
  const CheckpointInfo info = read_checkpoint(dir / "checkpoint", second);
  CHECK(info.episodes == 250);
  CHECK(info.csv_bytes == 1234);
  second.restore_records(first.records());
  second.run_until(600);
  for (std::size_t i = 0; i < 600; ++i) REQUIRE(second.records()[i].ret == whole.records()[i].ret);
  CHECK(std::memcmp(second.table().data(), whole.table().data(), sizeof(ParamRow) * whole.table().size()) == 0);
  std::filesystem::remove_all(dir);
}

TEST_CASE("train_to_directory: fresh, refuse to overwrite, resume, and its files") {
  const auto dir = temp_dir("run");
  TrainOptions o = small_options(300);
  o.checkpoint_every = 100;
  const RunResult r = train_to_directory(o, dir, RunMode::fresh, true);
  CHECK(!r.interrupted);
  CHECK(r.summary.episodes == 300);
  CHECK(std::filesystem::exists(dir / "summary.json"));
  CHECK(std::filesystem::exists(dir / "checkpoint"));
  const auto rows = parse_episodes_csv(read_text_file(dir / "episodes.csv"), 300);
  double cum = 0;
  for (const auto& e : rows) cum += e.ret;
  CHECK(cum == r.summary.cumulative_return);
  CHECK_THROWS_WITH(train_to_directory(o, dir, RunMode::fresh, true), Catch::Contains("--force"));
  CHECK(load_run_options(dir).episodes == 300);
  // Extending a finished run with --resume and more episodes continues from its checkpoint.
  TrainOptions more = o;
  more.episodes = 400;
  const RunResult r2 = train_to_directory(more, dir, RunMode::resume, true);
  CHECK(r2.summary.episodes == 400);
  const TrainOptions whole_o = [&] { TrainOptions w = o; w.episodes = 400; return w; }();
  Trainer whole(whole_o);
  whole.run_until(400);
  CHECK(whole.summary(1, 1).cumulative_return == r2.summary.cumulative_return);
  std::filesystem::remove_all(dir);
}

TEST_CASE("train_to_directory: a run whose files are hard links of another's leaves that run as it was") {
  // `lander sweep --reuse` takes finished runs by hard links; the log is the one file written in place.
  namespace fs = std::filesystem;
  const auto source = temp_dir("linked-source");
  const auto taken = temp_dir("linked-taken");
  TrainOptions o = small_options(200);
  o.checkpoint_every = 100;
  train_to_directory(o, source, RunMode::fresh, true);
  const std::string source_log = read_text_file(source / "episodes.csv");
  auto link_run = [&] {
    fs::remove_all(taken);
    fs::create_directories(taken);
    for (const auto& entry : fs::directory_iterator(source)) {
      if (entry.is_regular_file()) fs::create_hard_link(entry.path(), taken / entry.path().filename());
    }
    REQUIRE(fs::hard_link_count(source / "episodes.csv") == 2);
  };
  link_run();
  TrainOptions more = o;
  more.episodes = 300;
  CHECK(train_to_directory(more, taken, RunMode::resume, true).summary.episodes == 300);
  CHECK(read_text_file(source / "episodes.csv") == source_log);
  CHECK(parse_episodes_csv(read_text_file(taken / "episodes.csv"), 300).size() == 300);
  CHECK(fs::hard_link_count(source / "episodes.csv") == 1);
  link_run();
  train_to_directory(o, taken, RunMode::force, true);  // trained again from the start
  CHECK(read_text_file(source / "episodes.csv") == source_log);
  CHECK(read_text_file(taken / "episodes.csv") == source_log);  // the same seed: the same episodes
  fs::remove_all(source);
  fs::remove_all(taken);
}

TEST_CASE("train_to_directory: a failed resume changes nothing, a busy directory is refused") {
  const auto dir = temp_dir("keep");
  TrainOptions o = small_options(60);
  o.checkpoint_every = 30;
  train_to_directory(o, dir, RunMode::fresh, true);
  const auto snapshot = [&] {
    std::map<std::string, std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir)) files[e.path().filename().string()] = read_text_file(e.path());
    return files;
  };
  const auto before = snapshot();
  REQUIRE(before.count("summary.json") == 1);
  // Fewer episodes than the run holds: refused before config.json is rewritten with them.
  TrainOptions fewer = o;
  fewer.episodes = 10;
  CHECK_THROWS_WITH(train_to_directory(fewer, dir, RunMode::resume, true), Catch::Contains("already holds 60"));
  CHECK(snapshot() == before);
  // A corrupt checkpoint: refused, and the finished run's summary is still there.
  std::string bytes = before.at("checkpoint");
  bytes[bytes.size() / 3] ^= 0x04;
  write_file_atomically(dir / "checkpoint", bytes);
  CHECK_THROWS_WITH(train_to_directory(o, dir, RunMode::resume, true), Catch::Contains("CRC"));
  auto after = snapshot();
  after["checkpoint"] = before.at("checkpoint");
  CHECK(after == before);
  // A finished run whose checkpoint is gone cannot be resumed: starting again would replace it.
  std::filesystem::remove(dir / "checkpoint");
  CHECK_THROWS_WITH(train_to_directory(o, dir, RunMode::resume, true), Catch::Contains("no checkpoint"));
  after = snapshot();
  after["checkpoint"] = before.at("checkpoint");
  CHECK(after == before);
  write_file_atomically(dir / "checkpoint", before.at("checkpoint"));
  // Another trainer holds the directory: every mode is refused, and nothing is touched.
  {
    const ExclusiveLock other(dir, "held by the test");
    for (RunMode mode : {RunMode::resume, RunMode::force}) {
      CHECK_THROWS_WITH(train_to_directory(o, dir, mode, true), Catch::Contains("in use by another `lander train`"));
    }
    CHECK(snapshot() == before);
  }
  TrainOptions more = o;
  more.episodes = 90;
  CHECK(train_to_directory(more, dir, RunMode::resume, true).summary.episodes == 90);  // released
  std::filesystem::remove_all(dir);
}

TEST_CASE("a learner whose weights overflow stops with a clear error, one worker or several") {
  // 64 rows for 2,300 features at the paper's step sizes: the weights grow without bound and the
  // simulator refuses the first non-finite action. With workers the error must leave the threads.
  const int workers = GENERATE(1, 2);
  TrainOptions o = small_options(3000);
  o.coder.hash_bits = 6;
  o.workers = workers;
  Trainer t(o);
  CHECK_THROWS_WITH(t.run_until(o.episodes), Catch::Contains("learning diverged") && Catch::Contains("not finite"));
  CHECK(t.records().size() < o.episodes);
}

TEST_CASE("bad options and bad checkpoints give clear errors") {
  TrainOptions o = small_options(10);
  o.coder.lambda = -0.1;
  CHECK_THROWS_WITH(validate(o), Catch::Contains("--lambda"));
  o = small_options(10);
  o.agent.alpha_v = 0;
  CHECK_THROWS_WITH(validate(o), Catch::Contains("--alpha-v"));
  o = small_options(10);
  o.agent.alpha_u = NAN;
  CHECK_THROWS_WITH(validate(o), Catch::Contains("--alpha-u"));
  o = small_options(10);
  o.coder.subsets = "1,9";
  CHECK_THROWS_WITH(validate(o), Catch::Contains("--subsets"));

  const auto dir = temp_dir("badckpt");
  std::filesystem::create_directories(dir);
  const TrainOptions good = small_options(20);
  Trainer t(good);
  t.run_until(5);
  write_checkpoint(dir / "checkpoint", t, 0);
  TrainOptions other = good;
  other.coder.lambda = 0.5;
  Trainer t2(other);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", t2), Catch::Contains("another configuration"));
  // Flip one byte in the table: the CRC catches it. Truncate: reported as truncated.
  std::string bytes = read_text_file(dir / "checkpoint");
  bytes[bytes.size() / 2] ^= 0x10;
  write_file_atomically(dir / "checkpoint", bytes);
  Trainer t3(good);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", t3), Catch::Contains("CRC"));
  write_file_atomically(dir / "checkpoint", bytes.substr(0, 100));
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", t3), Catch::Contains("truncated"));
  write_file_atomically(dir / "checkpoint", "hello");
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", t3), Catch::Contains("truncated"));
  // A directory where a text file belongs (config.json, an experiment) says so, not "empty".
  std::filesystem::create_directories(dir / "config.json");
  CHECK_THROWS_WITH(read_text_file(dir / "config.json"), Catch::Contains("config.json: is a directory"));
  std::filesystem::remove(dir / "checkpoint");
  std::filesystem::create_directories(dir / "checkpoint");
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", t3), Catch::Contains("checkpoint: is a directory"));
  std::filesystem::remove_all(dir);
}

namespace {
double table_difference(const ParameterTable& a, const ParameterTable& b) {
  double worst = 0;
  for (std::uint32_t i = 0; i < a.size(); ++i)
    for (int o = 0; o < kParamCount; ++o) worst = std::max(worst, std::abs(static_cast<double>(a.data()[i].p[o]) - b.data()[i].p[o]));
  return worst;
}
double largest_weight(const ParameterTable& t) {
  double top = 0;
  for (std::uint32_t i = 0; i < t.size(); ++i)
    for (int o = 0; o < kParamCount; ++o) top = std::max(top, std::abs(static_cast<double>(t.data()[i].p[o])));
  return top;
}
// Lockstep episodes: before every one, agent b gets a's table and random state, so round-off cannot
// grow into a different trajectory and every episode is a fresh comparison. Both must take the same
// decisions to the same outcome; after(a's record, b's record) sees each pair. Returns the decisions.
template <class A, class B, class After>
std::int64_t lockstep(A& a, ParameterTable& ta, sim::Episode& ea, B& b, ParameterTable& tb, sim::Episode& eb,
                      int episodes, After after) {
  std::int64_t decisions = 0;
  for (int i = 0; i < episodes; ++i) {
    std::memcpy(tb.data(), ta.data(), sizeof(ParamRow) * ta.size());
    b.rng() = a.rng();
    const EpisodeRecord ra = a.run_episode(ea);
    const EpisodeRecord rb = b.run_episode(eb);
    REQUIRE(ra.decisions == rb.decisions);
    REQUIRE(ra.outcome == rb.outcome);
    decisions += ra.decisions;
    after(ra, rb);
  }
  return decisions;
}
}  // namespace

TEST_CASE("a bit flipped in a checkpoint's header is reported as corruption, not as another configuration") {
  TrainOptions o;
  o.episodes = 20;
  o.seed = 7;
  o.coder.hash_bits = 10;
  Trainer t(o);
  t.run_until(5);
  const auto dir = temp_dir("ckpthdr");
  std::filesystem::create_directories(dir);
  write_checkpoint(dir / "checkpoint", t, 0);
  const std::string good = read_text_file(dir / "checkpoint");
  // Header: magic 0..7, version 8..11, params 12..15, fingerprint 16..23, episodes 24..31,
  // csv_bytes 32..39, workers 40..43, rows 44..47.
  struct Flip {
    std::size_t byte;
    unsigned char mask;
  };
  const Flip flips[] = {{8, 0x04}, {16, 0x01}, {28, 0x01}, {12, 0x01}, {44, 0x01}};
  for (const Flip& f : flips) {
    std::string bad = good;
    bad[f.byte] = static_cast<char>(bad[f.byte] ^ f.mask);
    write_file_atomically(dir / "checkpoint", bad);
    Trainer u(o);
    INFO("byte " << f.byte);
    CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", u), Catch::Contains("corrupt"));
  }
  // A checkpoint of another configuration is still named as such.
  TrainOptions other = o;
  other.coder.lambda = 0.5;
  write_file_atomically(dir / "checkpoint", good);
  Trainer v(other);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", v), Catch::Contains("another configuration"));
  TrainOptions bigger = o;
  bigger.coder.hash_bits = 11;
  Trainer w(bigger);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", w), Catch::Contains("another configuration"));
  // And one that holds more episodes than asked for, as such.
  TrainOptions fewer = o;
  fewer.episodes = 3;
  Trainer x(fewer);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", x), Catch::Contains("already holds 5"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("every episode leaves the run counts in the table's rows empty") {
  // The counts are reset as the last states are written (DeferredTrace::flush): a count left over
  // would make a later window see a shared row that is not there. Both in-row slots, both accesses.
  const TileCoder coder(fw::kPaperConfig);
  REQUIRE(DeferredTrace::suitable(coder.layout()));
  const AgentOptions opt;
  ParameterTable table(coder.layout().table_size, coder.weights().sum, opt);
  Agent<PlainAccess> a(coder, table.data(), opt, 5, 0);
  Agent<SharedAccess> b(coder, table.data(), opt, 6, 1);
  sim::Episode ea, eb;
  const auto counted_rows = [&table] {
    std::uint32_t n = 0;
    for (std::uint32_t i = 0; i < table.size(); ++i)
      for (int s = 0; s < kRowRunSlots; ++s)
        n += table.data()[i].run_position[s] != RunOwner::kNone || table.data()[i].runs[s] != 0 ? 1u : 0u;
    return n;
  };
  std::int32_t longest = 0;
  for (int i = 1; i <= 300; ++i) {
    longest = std::max({longest, a.run_episode(ea).decisions, b.run_episode(eb).decisions});
    if (i % 100 == 0) REQUIRE(counted_rows() == 0);
  }
  // Queues filled: states left by eviction too, not only at the end.
  CHECK(longest > coder.layout().trace_capacity + 1);
}

TEST_CASE("deferred writes learn what the plain queue update learns, episode by episode") {
  // The deferred agent in lockstep with the plain one (late, long episodes included). The overlaps
  // are checked against sorted dot products.
  // The small table crowds many of the window's runs onto shared rows; lambda = 0 and 0.9 give
  // queues of 1 and 29 entries. In the crowded table the deferred agent is worker 2, which keeps
  // its run counts in an array of its own (as a third Hogwild worker does); the others in the row.
  struct Case {
    int hash_bits;
    double lambda;
    int pretrain;
    int worker;
  };
  const Case c = GENERATE(Case{20, 0.75, 2000, 0}, Case{16, 0.75, 2000, 2}, Case{20, 0.0, 500, 0}, Case{20, 0.9, 500, 0});
  fw::TileCoderConfig cfg = fw::kPaperConfig;
  cfg.hash_bits = c.hash_bits;
  cfg.lambda = c.lambda;
  const TileCoder coder(cfg);
  CHECK(DeferredTrace::suitable(coder.layout()) == (c.hash_bits == 20));
  const AgentOptions opt;
  ParameterTable ta(coder.layout().table_size, coder.weights().sum, opt);
  ParameterTable tb(coder.layout().table_size, coder.weights().sum, opt);
  Agent<PlainAccess> a(coder, ta.data(), opt, 3);
  Agent<PlainAccess> b(coder, tb.data(), opt, 3, c.worker);
  a.set_scheme(Agent<PlainAccess>::Scheme::deferred);
  b.set_scheme(Agent<PlainAccess>::Scheme::deferred);
  sim::Episode ea, eb;
  for (int i = 0; i < c.pretrain; ++i) a.run_episode(ea);  // to where episodes are longer
  a.set_scheme(Agent<PlainAccess>::Scheme::queue);
  b.check_overlaps(true);
  // The f32 table is rounded at every write: the queue update writes a row about once a decision
  // (once per position on it: more in the crowded table), the deferred writes once per queued state.
  // Their tables differ by a few roundings of the largest weight per decision of the episode
  // (measured: at most 0.56, 1.4 in the 2^16 table); the actions by as little, which the episode's
  // contacts amplify in the return (measured: 3e-6). The overlaps are computed in f64 and exact.
  double worst_return = 0, worst_table = 0, worst_roundings = 0;
  const std::int64_t decisions = lockstep(a, ta, ea, b, tb, eb, 40, [&](const EpisodeRecord& ra, const EpisodeRecord& rb) {
    worst_return = std::max(worst_return, std::abs(ra.ret - rb.ret));
    const double diff = table_difference(ta, tb);
    worst_table = std::max(worst_table, diff);
    worst_roundings = std::max(worst_roundings, diff / (largest_weight(ta) * kF32Rounding * ra.decisions));
  });
  INFO("hash bits " << c.hash_bits << " lambda " << c.lambda << " decisions " << decisions << " return " << worst_return
                    << " table " << worst_table << " (" << worst_roundings << " roundings a decision) overlap "
                    << b.max_overlap_error());
  CHECK(decisions > 300);
  CHECK(worst_return < 1e-4);
  CHECK(worst_roundings <= 4.0);
  CHECK(b.max_overlap_error() < 1e-9);
}

TEST_CASE("write epochs tell a reader whether another worker has written since its snapshot") {
  WriteEpochs epochs(3);
  std::uint64_t seen[3] = {};
  REQUIRE(epochs.snapshot(0, seen));
  CHECK(epochs.unchanged(0, seen));
  epochs.begin_write(0);  // a worker's own writes are not the others'
  epochs.end_write(0);
  CHECK(epochs.unchanged(0, seen));
  epochs.begin_write(2);
  CHECK_FALSE(epochs.unchanged(0, seen));  // another worker began to write
  CHECK_FALSE(epochs.snapshot(0, seen));   // and is still writing: what is read now may be torn
  epochs.end_write(2);
  REQUIRE(epochs.snapshot(0, seen));
  CHECK(epochs.unchanged(0, seen));
  epochs.begin_write(1);
  epochs.end_write(1);
  CHECK_FALSE(epochs.unchanged(0, seen));  // a whole write in between
  CHECK(epochs.snapshot(1, seen));         // worker 1's own write, as seen by itself
}

TEST_CASE("a Hogwild agent alone with write epochs skips every re-read and learns bit for bit what one worker learns") {
  // No other worker writes: each decision uses the values its draw read, as one worker does, so the
  // two agents compute the same numbers in the same order.
  PaperTables tables;
  auto& [coder, opt, ta, tb] = tables;
  WriteEpochs epochs(2);
  Agent<PlainAccess> a(coder, ta.data(), opt, 12);
  Agent<SharedAccess> b(coder, tb.data(), opt, 12, 0, &epochs);
  REQUIRE(b.scheme() == Agent<SharedAccess>::Scheme::deferred);
  sim::Episode ea, eb;
  for (int i = 0; i < 200; ++i) {
    const EpisodeRecord ra = a.run_episode(ea);
    const EpisodeRecord rb = b.run_episode(eb);
    REQUIRE(ra.ret == rb.ret);
    REQUIRE(ra.decisions == rb.decisions);
  }
  CHECK(b.decisions() > 1000);
  CHECK(b.reread_skipped() == b.decisions());
  CHECK(std::memcmp(ta.data(), tb.data(), sizeof(ParamRow) * ta.size()) == 0);
  // While another worker writes, every decision reads s again.
  const std::uint64_t skipped = b.reread_skipped(), decisions = b.decisions();
  epochs.begin_write(1);
  for (int i = 0; i < 5; ++i) b.run_episode(eb);
  epochs.end_write(1);
  CHECK(b.decisions() > decisions);
  CHECK(b.reread_skipped() == skipped);
}

TEST_CASE("a Hogwild agent alone learns what a one-worker agent learns") {
  // A Hogwild agent reads V(s) and the actors at s again after the step (other workers may have
  // written). Alone on its table, its re-reads and its atomic accesses must give back what a
  // one-worker agent uses, to round-off: in lockstep episodes both follow the same trajectories.
  PaperTables tables;
  auto& [coder, opt, ta, tb] = tables;
  Agent<PlainAccess> a(coder, ta.data(), opt, 11);
  Agent<SharedAccess> b(coder, tb.data(), opt, 11);
  REQUIRE(b.scheme() == Agent<SharedAccess>::Scheme::deferred);
  sim::Episode ea, eb;
  for (int i = 0; i < 1500; ++i) a.run_episode(ea);

  double worst_return = 0;
  const std::int64_t decisions = lockstep(a, ta, ea, b, tb, eb, 40, [&](const EpisodeRecord& ra, const EpisodeRecord& rb) {
    worst_return = std::max(worst_return, std::abs(ra.ret - rb.ret));
  });
  INFO("decisions " << decisions << " worst return difference " << worst_return);
  CHECK(decisions > 300);
  CHECK(worst_return < 1e-6);
}

TEST_CASE("imitation fits the baseline's commands into the tile coder: the error falls, and it is deterministic") {
  ImitateOptions o;
  o.rounds = 3;
  o.episodes = 100;
  std::vector<ImitateRound> rounds;
  const ParameterTable a = imitate_baseline(o, [&](const ImitateRound& r) { rounds.push_back(r); });
  REQUIRE(rounds.size() == 3);
  for (int r = 0; r < 3; ++r) {
    CHECK(rounds[static_cast<std::size_t>(r)].round == r);
    CHECK(rounds[static_cast<std::size_t>(r)].beta == std::ldexp(1.0, -r));
    CHECK(rounds[static_cast<std::size_t>(r)].flown.episodes == 100);
  }
  // Round 0 flies the baseline itself: it lands what the baseline lands.
  CHECK(rounds[0].flown.landing_rate >= 0.98);
  // On the states of 20 other episodes the baseline flies, the greedy commands of the fitted table
  // are far closer to the baseline's than those of the initial table.
  const TileCoder coder(make_config(o.coder));
  const auto rms_error = [&](const ParameterTable& table) {
    const sim::BaselineController baseline;
    double sq = 0.0;
    int n = 0;
    learn::FlightOptions fo;
    fo.episodes = 20;
    fo.seed = 99;
    learn::fly([&](const sim::Observation& w) {
      const sim::Action b = baseline.step(w);
      const double e = greedy_action(coder, table.data(), w).thrust - b.thrust;
      sq += e * e;
      ++n;
      return b;
    }, fo);
    return std::sqrt(sq / n);
  };
  const ParameterTable initial(coder.layout().table_size, coder.weights().sum, AgentOptions{});
  const double before = rms_error(initial), after = rms_error(a);
  INFO("rms thrust error before " << before << ", after " << after);
  CHECK(after < 0.5 * before);
  // Only the two mu columns learn; the same options give the same table, bit for bit.
  const ParameterTable b = imitate_baseline(o);
  const auto init = ParameterTable::initial_row(TileCoder(make_config(o.coder)).weights().sum, AgentOptions{});
  bool same = true, mu_moved = false, others_kept = true;
  for (std::uint32_t i = 0; i < a.size(); ++i) {
    same = same && std::memcmp(a.data()[i].p, b.data()[i].p, sizeof a.data()[i].p) == 0;
    mu_moved = mu_moved || a.data()[i].p[kThrustMu] != static_cast<Weight>(init[kThrustMu]);
    for (int p : {kCritic, kThrustS, kRcsS}) others_kept = others_kept && a.data()[i].p[p] == static_cast<Weight>(init[p]);
  }
  CHECK(same);
  CHECK(mu_moved);
  CHECK(others_kept);

  ImitateOptions bad;
  bad.alpha = 0.0;
  CHECK_THROWS_WITH(validate(bad), Catch::Contains("--alpha"));
  bad = {};
  bad.rounds = 0;
  CHECK_THROWS_WITH(validate(bad), Catch::Contains("--rounds"));
}

TEST_CASE("mu is clamped to [a_min - 3 sigma, a_max + 3 sigma], sigma(s) unchanged, for both actors") {
  for (const ActorBounds& b : {thrust_bounds(), rcs_bounds()}) {
    for (double s : {-3.0, 0.0, 2.5}) {
      const double sigma = b.sigma(s);
      CHECK(actor_state(b, 1e3, s).mu == b.a_max + 3.0 * sigma);
      CHECK(actor_state(b, -1e3, s).mu == b.a_min - 3.0 * sigma);
      for (double inside : {b.a_max + 2.9 * sigma, b.a_min - 2.9 * sigma, 0.5 * (b.a_min + b.a_max)}) {
        CHECK(actor_state(b, inside, s).mu == inside);
      }
      CHECK(actor_state(b, 1e3, s).sigma == sigma);
      // Not differentiated: at the clamped mu the formulas still give a nonzero mu gradient.
      CHECK(actor_gradient(b, actor_state(b, 1e3, s), b.a_max, true).dlog_dmu != 0.0);
    }
  }
}

TEST_CASE("a truncated normal with no mass on the range gets g_mu = g_sigma = 0, so Var = sigma^2") {
  // mu 10^5 sigmas above the range: Z = Phi(beta) - Phi(alpha) is 0 and both quotients 0/0.
  const fw::TruncatedNormal<HostMath> tn(1e3, 0.01, 0.0, 1.0, true);
  CHECK(tn.g_sigma == 0.0);
  CHECK(tn.g_mu == 0.0);
  CHECK(tn.variance() == 0.01 * 0.01);
  const fw::TruncatedNormal<HostMath> below(-1e3, 0.01, 0.0, 1.0, true);
  CHECK(below.g_sigma == 0.0);
  CHECK(below.g_mu == 0.0);
}

TEST_CASE("gamma discounts V(s') in the TD error, not only the trace") {
  // (gamma, lambda) = (1, 0.5) and (0.5, 1) give the same trace decay 0.5 (capacity 5) and the same
  // first episode (the weights start equal); only delta's gamma V(s') tells them apart.
  for (int hash_bits : {14, 20}) {  // the queue scheme, and the deferred writes of a large table
    auto table_after_one_episode = [hash_bits](double gamma, double lambda) {
      fw::TileCoderConfig c = fw::kPaperConfig;
      c.hash_bits = hash_bits;
      c.gamma = gamma;
      c.lambda = lambda;
      const TileCoder coder(c);
      REQUIRE(coder.layout().trace_capacity == 5);
      const AgentOptions opt;
      ParameterTable table(coder.layout().table_size, coder.weights().sum, opt);
      Agent<PlainAccess> agent(coder, table.data(), opt, 21);
      REQUIRE(agent.scheme() == (hash_bits == 14 ? Agent<PlainAccess>::Scheme::queue : Agent<PlainAccess>::Scheme::deferred));
      sim::Episode env;
      const EpisodeRecord rec = agent.run_episode(env);
      REQUIRE(rec.decisions > 1);  // at least one non-terminal update, where V(s') counts
      return std::vector<ParamRow>(table.data(), table.data() + table.size());
    };
    const auto a = table_after_one_episode(1.0, 0.5);
    const auto b = table_after_one_episode(0.5, 1.0);
    INFO("hash bits " << hash_bits);
    CHECK(std::memcmp(a.data(), b.data(), a.size() * sizeof(ParamRow)) != 0);
  }
}

TEST_CASE("validate: episodes, checkpoint_every and critic_v0 at their bounds' edges") {
  TrainOptions o = small_options(kMaxEpisodes);
  CHECK_NOTHROW(validate(o));
  o.episodes = kMaxEpisodes + 1;
  CHECK_THROWS_WITH(validate(o), Catch::Contains("--episodes"));
  o.episodes = 0;
  CHECK_THROWS_WITH(validate(o), Catch::Contains("--episodes"));
  o = small_options(10);
  o.checkpoint_every = 1;
  CHECK_NOTHROW(validate(o));
  o.checkpoint_every = 0;
  CHECK_THROWS_WITH(validate(o), Catch::Contains("--checkpoint-every"));
  o = small_options(10);
  for (double v0 : {1e6, -1e6}) {
    o.agent.critic_v0 = v0;
    CHECK_NOTHROW(validate(o));
    o.agent.critic_v0 = std::nextafter(v0, 2 * v0);
    CHECK_THROWS_WITH(validate(o), Catch::Contains("critic_v0"));
  }
}

TEST_CASE("the run fingerprint covers every option that changes what is learned, and only those") {
  const TrainOptions base = small_options(100);
  const std::uint64_t f = fingerprint(base);
  const std::vector<std::pair<const char*, std::function<void(TrainOptions&)>>> changes = {
      {"subsets", [](TrainOptions& o) { o.coder.subsets = "1,2"; }},
      {"exponent", [](TrainOptions& o) { o.coder.exponent = 0.25; }},
      {"hash_bits", [](TrainOptions& o) { o.coder.hash_bits = 15; }},
      {"lambda", [](TrainOptions& o) { o.coder.lambda = 0.5; }},
      {"gamma", [](TrainOptions& o) { o.coder.gamma = 0.99; }},
      {"threshold", [](TrainOptions& o) { o.coder.threshold = 0.01; }},
      {"alpha_v", [](TrainOptions& o) { o.agent.alpha_v = 0.05; }},
      {"alpha_u", [](TrainOptions& o) { o.agent.alpha_u = 0.05; }},
      {"critic_v0", [](TrainOptions& o) { o.agent.critic_v0 = 0.0; }},
      {"truncated", [](TrainOptions& o) { o.agent.truncated = false; }},
      {"variant", [](TrainOptions& o) { o.variant = sim::Variant::strict; }},
      {"seed", [](TrainOptions& o) { o.seed = 8; }},
      {"workers", [](TrainOptions& o) { o.workers = 2; }}};
  for (const auto& change : changes) {
    INFO(change.first);
    TrainOptions o = base;
    change.second(o);
    CHECK(fingerprint(o) != f);
  }
  TrainOptions same = base;
  same.episodes = 5000;
  same.checkpoint_every = 7;
  same.coder.subsets = "6,2,1";  // the same set in another order
  CHECK(fingerprint(same) == f);
}

TEST_CASE("config.json: written options read back; an older one without gamma, critic_v0 or checkpoint_every gets 1, 1 and 5000") {
  TrainOptions o = small_options(123);
  o.seed = 99;
  o.coder.lambda = 0.5;
  o.coder.gamma = 0.75;
  o.agent.critic_v0 = -2.0;
  o.checkpoint_every = 40;
  o.workers = 3;
  const std::string text = config_json(o);
  CHECK(text.find("\"reproducible\": false") != std::string::npos);
  CHECK(config_json(small_options(5)).find("\"reproducible\": true") != std::string::npos);
  const TrainOptions back = options_from_config_json(text);
  CHECK(fingerprint(back) == fingerprint(o));
  CHECK(back.episodes == 123);
  CHECK(back.checkpoint_every == 40);
  CHECK(back.coder.gamma == 0.75);
  CHECK(back.agent.critic_v0 == -2.0);
  // Without the keys that later versions added.
  auto without = [](std::string t, const std::string& key) {
    const std::size_t at = t.find("  \"" + key + "\"");
    REQUIRE(at != std::string::npos);
    return t.erase(at, t.find('\n', at) + 1 - at);
  };
  const TrainOptions old = options_from_config_json(without(without(without(text, "gamma"), "critic_v0"), "checkpoint_every"));
  CHECK(old.coder.gamma == 1.0);
  CHECK(old.agent.critic_v0 == 1.0);
  CHECK(old.checkpoint_every == 5000);
  CHECK(old.coder.lambda == 0.5);
}

TEST_CASE("the summary: the last 2000 episodes' mean return and landing rate, and this invocation's decisions per second") {
  Trainer t(small_options(3000));
  std::vector<EpisodeRecord> records(2500);
  std::uint64_t decisions = 0;
  for (std::size_t i = 0; i < records.size(); ++i) {
    records[i].ret = static_cast<double>(i);
    records[i].outcome = i % 5 == 0 ? sim::Outcome::landed : sim::Outcome::crashed;
    records[i].decisions = static_cast<std::int32_t>(i % 7);
    decisions += i % 7;
  }
  t.restore_records(records);
  const TrainSummary s = t.summary(4.0, 1000);
  CHECK(s.episodes == 2500);
  CHECK(s.cumulative_return == 2499.0 * 2500.0 / 2);
  CHECK(s.last2000_mean_return == (500.0 + 2499.0) / 2);  // episodes 501..2500
  CHECK(s.last2000_landing_rate == 400.0 / 2000.0);
  CHECK(s.decisions == decisions);
  CHECK(s.decisions_per_second == 250.0);  // 1000 decisions in 4 s, not the run's
  records.resize(10);
  t.restore_records(records);
  CHECK(t.summary(1.0, 0).last2000_mean_return == 4.5);  // fewer than 2000: all of them
  CHECK(t.summary(1.0, 0).last2000_landing_rate == 0.2);
}

TEST_CASE("an episode log holding more rows than its checkpoint's count is refused") {
  EpisodeRecord r;
  const std::string log = std::string(kEpisodesHeader) + episode_row(1, r) + episode_row(2, r) + episode_row(3, r);
  CHECK(parse_episodes_csv(log, 3).size() == 3);
  CHECK_THROWS_WITH(parse_episodes_csv(log, 2, "RUN/episodes.csv"), "RUN/episodes.csv holds 3 episodes, the checkpoint 2");
}

TEST_CASE("train_to_directory: a resume that fails while training leaves no summary claiming the run finished") {
  // 64 rows for 2,300 features: the weights overflow within the first few hundred episodes.
  const auto dir = temp_dir("unfinished");
  TrainOptions o = small_options(5);
  o.coder.hash_bits = 6;
  o.checkpoint_every = 5;
  train_to_directory(o, dir, RunMode::fresh, true);
  REQUIRE(std::filesystem::exists(dir / "summary.json"));
  TrainOptions more = o;
  more.episodes = 3000;
  CHECK_THROWS_WITH(train_to_directory(more, dir, RunMode::resume, true), Catch::Contains("learning diverged"));
  CHECK(!std::filesystem::exists(dir / "summary.json"));
  CHECK(load_run_options(dir).episodes == 3000);
  std::filesystem::remove_all(dir);
}

TEST_CASE("train_to_directory: a run resumed by the same build records no earlier build") {
  const auto dir = temp_dir("samebuild");
  TrainOptions o = small_options(20);
  o.checkpoint_every = 10;
  train_to_directory(o, dir, RunMode::fresh, true);
  TrainOptions more = o;
  more.episodes = 30;
  train_to_directory(more, dir, RunMode::resume, true);
  const std::string config = read_text_file(dir / "config.json");
  CHECK(config.find("\"build\"") != std::string::npos);
  CHECK(config.find("earlier_builds") == std::string::npos);
  CHECK(run_builds(dir).size() == 1);
  std::filesystem::remove_all(dir);
}

TEST_CASE("train_to_directory: a symbolic link named like a temporary file makes the directory not empty") {
  namespace fs = std::filesystem;
  const auto dir = temp_dir("tmplink");
  const auto elsewhere = temp_dir("tmplink-target");
  fs::create_directories(dir);
  write_file_atomically(elsewhere, "someone's file");
  fs::create_symlink(elsewhere, dir / "checkpoint.tmp");
  CHECK_THROWS_WITH(train_to_directory(small_options(5), dir, RunMode::fresh, true), Catch::Contains("is not empty"));
  CHECK(fs::is_symlink(dir / "checkpoint.tmp"));
  CHECK(read_text_file(elsewhere) == "someone's file");
  fs::remove_all(dir);
  fs::remove(elsewhere);
}

TEST_CASE("train_to_directory: a fresh run removes the temporaries a killed run left, even if it then fails") {
  const auto dir = temp_dir("leftovers");
  std::filesystem::create_directories(dir);
  for (const char* f : {"checkpoint.tmp", "summary.json.tmp", "config.json.tmp"}) write_file_atomically(dir / f, "left over");
  TrainOptions o = small_options(3000);  // diverges (64 rows) before its first checkpoint
  o.coder.hash_bits = 6;
  CHECK_THROWS_WITH(train_to_directory(o, dir, RunMode::fresh, true), Catch::Contains("learning diverged"));
  for (const char* f : {"checkpoint.tmp", "summary.json.tmp", "config.json.tmp"}) {
    INFO(f);
    CHECK(!std::filesystem::exists(dir / f));
  }
  std::filesystem::remove_all(dir);
}

TEST_CASE("train_to_directory: a resume without a checkpoint starts a log of its own, leaving a hard-linked one as it was") {
  // A run killed before its first checkpoint, its files hard links of another run's (cp -l): --resume
  // starts it again from the beginning, with a new episodes.csv, not by truncating the shared one.
  namespace fs = std::filesystem;
  const auto source = temp_dir("nockpt-source");
  const auto taken = temp_dir("nockpt-taken");
  TrainOptions o = small_options(20);
  o.checkpoint_every = 10;
  train_to_directory(o, source, RunMode::fresh, true);
  const std::string source_log = read_text_file(source / "episodes.csv");
  fs::create_directories(taken);
  for (const char* f : {"episodes.csv", "config.json"}) fs::create_hard_link(source / f, taken / f);
  TrainOptions fewer = o;
  fewer.episodes = 10;
  CHECK(train_to_directory(fewer, taken, RunMode::resume, true).summary.episodes == 10);
  CHECK(read_text_file(source / "episodes.csv") == source_log);
  CHECK(parse_episodes_csv(read_text_file(taken / "episodes.csv"), 10).size() == 10);
  CHECK(fs::hard_link_count(source / "episodes.csv") == 1);
  fs::remove_all(source);
  fs::remove_all(taken);
}

TEST_CASE("a checkpoint header whose sizes do not fit this run is named as such, before its rows are read") {
  TrainOptions o = small_options(20);
  o.coder.hash_bits = 10;
  Trainer t(o);
  t.run_until(5);
  const auto dir = temp_dir("ckptsizes");
  std::filesystem::create_directories(dir);
  write_checkpoint(dir / "checkpoint", t, 0);
  const std::string good = read_text_file(dir / "checkpoint");
  // params_per_row 12..15, workers 40..43, rows 44..47: low bits only (a high bit in workers would
  // size a vector of random states by it).
  for (std::size_t byte : {12, 40, 44}) {
    std::string bad = good;
    bad[byte] = static_cast<char>(bad[byte] ^ 0x02);
    write_file_atomically(dir / "checkpoint", bad);
    Trainer u(o);
    INFO("byte " << byte);
    CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", u), Catch::Contains("corrupt") && Catch::Contains("header does not match the run"));
  }
  std::filesystem::remove_all(dir);
}

TEST_CASE("a checkpoint with bytes after its CRC is refused") {
  TrainOptions o = small_options(20);
  o.coder.hash_bits = 10;
  Trainer t(o);
  t.run_until(5);
  const auto dir = temp_dir("ckpttrail");
  std::filesystem::create_directories(dir);
  write_checkpoint(dir / "checkpoint", t, 0);
  write_file_atomically(dir / "checkpoint", read_text_file(dir / "checkpoint") + std::string(1, '\0'));
  Trainer u(o);
  CHECK_THROWS_WITH(read_checkpoint(dir / "checkpoint", u), Catch::Contains("trailing bytes"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("train_to_directory: a run killed after its last checkpoint, before its summary, is finished by a resume") {
  const auto dir = temp_dir("nosummary");
  TrainOptions o = small_options(20);
  o.checkpoint_every = 10;
  const RunResult first = train_to_directory(o, dir, RunMode::fresh, true);
  std::filesystem::remove(dir / "summary.json");
  const RunResult r = train_to_directory(o, dir, RunMode::resume, true);
  CHECK(r.summary.episodes == 20);
  CHECK(r.summary.cumulative_return == first.summary.cumulative_return);
  CHECK(std::filesystem::exists(dir / "summary.json"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("imitate and rescue options: validate at the edges of their ranges") {
  ImitateOptions im;
  im.alpha = 1.0;
  im.rounds = 1;
  im.episodes = 1;
  CHECK_NOTHROW(validate(im));
  im.rounds = kMaxImitateRounds;
  im.episodes = kMaxImitateEpisodes;
  CHECK_NOTHROW(validate(im));
  // One check for both option types: validate(o) throws a message that contains `message`.
  const auto refused = [](const auto& o, const char* message) { CHECK_THROWS_WITH(validate(o), Catch::Contains(message)); };
  ImitateOptions o = im;
  o.alpha = std::nextafter(1.0, 2.0);
  refused(o, "--alpha must be in (0, 1]");
  o.alpha = 0.0;
  refused(o, "--alpha must be in (0, 1]");
  o = im;
  o.rounds = 0;
  refused(o, "--rounds");
  o.rounds = kMaxImitateRounds + 1;
  refused(o, "--rounds");
  o = im;
  o.episodes = 0;
  refused(o, "--episodes");
  o.episodes = kMaxImitateEpisodes + 1;
  refused(o, "--episodes");

  RescueOptions rs;
  rs.grid_levels = 2;
  rs.grid_depth = 0;
  rs.horizon = 1;
  rs.samples = 0;
  CHECK_NOTHROW(validate(rs));
  rs.grid_levels = kMaxRescueGridLevels;
  rs.grid_depth = kMaxRescueGridDepth;
  rs.horizon = kMaxRescueHorizon;
  rs.samples = kMaxRescueSamples;
  CHECK_NOTHROW(validate(rs));
  RescueOptions r = rs;
  r.grid_levels = 1;  // one level: no step between levels, a division by zero
  refused(r, "grid levels must be in [2, 9]");
  r.grid_levels = kMaxRescueGridLevels + 1;
  refused(r, "grid levels must be in [2, 9]");
  r = rs;
  r.grid_depth = -1;
  refused(r, "grid depth must be in [0, 6]");
  r.grid_depth = kMaxRescueGridDepth + 1;
  refused(r, "grid depth must be in [0, 6]");
  r = rs;
  r.horizon = 0;
  refused(r, "horizon must be in [1, 1200]");
  r = rs;
  r.samples = kMaxRescueSamples + 1;
  refused(r, "samples must be at most");
}

TEST_CASE("rescue commands: the grid spans both ranges, thrust by index / levels and RCS by index % levels; bang-bang takes the ends") {
  const double t = sim::constants::kThrustMax, r = sim::constants::kRcsMax;
  const auto command = [](sim::Action a) { return std::pair<double, double>{a.thrust, a.rcs}; };
  using P = std::pair<double, double>;
  CHECK(command(rescue_grid_command(0, 5)) == P{0.0, -r});
  CHECK(command(rescue_grid_command(4, 5)) == P{0.0, r});
  CHECK(command(rescue_grid_command(7, 5)) == P{0.25 * t, 0.0});
  CHECK(command(rescue_grid_command(20, 5)) == P{t, -r});
  CHECK(command(rescue_grid_command(24, 5)) == P{t, r});
  CHECK(command(rescue_grid_command(3, 2)) == P{t, r});
  CHECK(command(rescue_sample_command(0.25, 0.75, false)) == P{0.25 * t, 0.5 * r});
  CHECK(command(rescue_sample_command(0.25, 0.75, true)) == P{0.0, r});
  CHECK(command(rescue_sample_command(0.75, 0.25, true)) == P{t, -r});
}
