// The tile coder and the fixed-capacity core (SPEC 3): counts, encoding rules, weights, queues.
#include <catch2/catch.hpp>
#include <cstring>
#include <cmath>
#include <limits>
#include <set>
#include <vector>

#include "lander/fw/ring_buffer.hpp"
#include "lander/fw/rng.hpp"
#include "lander/learn/coder.hpp"

using namespace lander;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {
constexpr fw::TileCoderConfig with_subsets(std::initializer_list<int> sizes) {
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.subset_sizes = fw::subset_bits(sizes);
  return c;
}

std::vector<std::uint32_t> encode(const learn::TileCoder& coder, const fw::Observation& o, std::uint8_t* status = nullptr) {
  std::vector<std::uint32_t> idx(coder.active() + 8, 0xFFFFFFFFu);
  const std::uint8_t s = coder.encode(o, idx.data());
  if (status) *status = s;
  for (std::size_t i = coder.active(); i < idx.size(); ++i) REQUIRE(idx[i] == 0xFFFFFFFFu);  // no overrun
  idx.resize(coder.active());
  return idx;
}
}  // namespace

// Counts are compile-time constants too (static_asserts in tile_config.hpp for the paper's).
static_assert(fw::make_layout(with_subsets({6})).active == 2048);
static_assert(fw::make_layout(with_subsets({0, 1, 2, 6})).active == 2301);

TEST_CASE("feature counts of the paper's configuration and of other subset lists") {
  struct Case {
    std::initializer_list<int> subsets;
    int families;
    std::uint32_t active;
    std::uint64_t total;
    bool hashed;
    std::uint32_t table;
  };
  const Case cases[] = {
      {{1, 2, 6}, 22, 2300, 162580216ULL, true, 1u << 20},
      {{6}, 1, 2048, 2048ULL * 79380ULL, true, 1u << 20},
      {{1, 2}, 21, 252, 156 + 9820, false, 156 + 9820},
      {{0, 1, 2, 6}, 23, 2301, 162580217ULL, true, 1u << 20},
  };
  for (const Case& c : cases) {
    const fw::Layout L = fw::make_layout(with_subsets(c.subsets));
    REQUIRE(L.ok());
    CHECK(L.family_count == c.families);
    CHECK(L.active == c.active);
    CHECK(L.raw_total == c.total);
    CHECK(L.hashed == c.hashed);
    CHECK(L.table_size == c.table);
  }
}

TEST_CASE("trace capacity is ceil(log_{gamma lambda}(threshold)), exactly") {
  CHECK(fw::trace_capacity(0.75, 0.05) == 11);
  CHECK(fw::trace_capacity(0.5, 0.05) == 5);
  CHECK(fw::trace_capacity(0.9, 0.05) == 29);
  CHECK(fw::trace_capacity(0.0, 0.05) == 1);
  CHECK(fw::trace_capacity(1.0, 0.05) == fw::kMaxTraceCapacity);
  // Exact ties: 0.5^5 == 0.03125 exactly, so 5 suffices; a hair above needs 5, a hair below 6.
  CHECK(fw::trace_capacity(0.5, 0.03125) == 5);
  CHECK(fw::trace_capacity(0.5, std::nextafter(0.03125, 1.0)) == 5);
  CHECK(fw::trace_capacity(0.5, std::nextafter(0.03125, 0.0)) == 6);
  CHECK(fw::trace_capacity(0.25, 0.25) == 1);
  // Against libm away from ties.
  fw::Rng rng(3);
  for (int i = 0; i < 2000; ++i) {
    const double d = rng.uniform(0.01, 0.98);
    const double t = rng.uniform(0.001, 0.9);
    const double l = std::log(t) / std::log(d);
    if (std::abs(l - std::round(l)) < 1e-9) continue;
    CHECK(fw::trace_capacity(d, t) == std::max(1, static_cast<int>(std::ceil(l))));
  }
}

TEST_CASE("configuration errors are reported") {
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.lambda = 1.5;
  CHECK(fw::validate(c) == fw::ConfigError::bad_lambda);
  c = fw::kPaperConfig;
  c.variables[2].width = 0.0;
  CHECK(fw::validate(c) == fw::ConfigError::bad_width);
  c = fw::kPaperConfig;
  c.subset_sizes = 0;
  CHECK(fw::validate(c) == fw::ConfigError::bad_subsets);
  // theta wraps, so its range is unused; it must still be numbers, as a blob's bytes may not be.
  for (const double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    c = fw::kPaperConfig;
    c.variables[fw::kTheta].lo = bad;
    CHECK(fw::validate(c) == fw::ConfigError::bad_range);
    c = fw::kPaperConfig;
    c.variables[fw::kTheta].hi = -bad;
    CHECK(fw::validate(c) == fw::ConfigError::bad_range);
  }
  CHECK_THROWS_AS(learn::parse_subsets("1,7"), std::invalid_argument);
  CHECK_THROWS_AS(learn::parse_subsets("1,1"), std::invalid_argument);
  CHECK_THROWS_AS(learn::parse_subsets("a"), std::invalid_argument);
  CHECK(learn::parse_subsets("6,2,1") == fw::subset_bits({1, 2, 6}));
  CHECK(learn::format_subsets(fw::subset_bits({0, 6})) == "0,6");
}

TEST_CASE("counts that would overflow are configuration errors, not wrapped") {
  // Four variables of 2^16 tiles: the 4-D tiling has 2^64 tiles, which a 64-bit product wraps to 0
  // (a blob with it used to pass, with a one-row table that the unhashed indices overran).
  fw::TileCoderConfig c = fw::kPaperConfig;
  for (auto& v : c.variables) {
    v.tiles = fw::kMaxTiles;
    v.width = 1.0;
    v.lo = 0.0;
    v.hi = 100.0;
    v.wraps = false;
  }
  c.subset_sizes = fw::subset_bits({0, 4});
  REQUIRE(fw::validate(c) == fw::ConfigError::ok);
  CHECK(fw::coder_size(c).error == fw::ConfigError::too_many_tiles);
  CHECK(fw::make_layout(c).error == fw::ConfigError::too_many_tiles);
  c.subset_sizes = fw::subset_bits({2});  // 2^32 tiles a tiling: still one too many
  CHECK(fw::coder_size(c).error == fw::ConfigError::too_many_tiles);
  for (auto& v : c.variables) v.tiles = 1 << 15;  // 2^30: fine
  CHECK(fw::coder_size(c).ok());

  // 32 offsets for every variable: the 6-D family alone has 2^30 tilings, and with every subset the
  // active count would wrap 32 bits.
  c = fw::kPaperConfig;
  for (auto& v : c.variables) v.offsets = fw::kMaxOffsets;
  c.subset_sizes = fw::subset_bits({0, 1, 2, 3, 4, 5, 6});
  REQUIRE(fw::validate(c) == fw::ConfigError::ok);
  CHECK(fw::coder_size(c).error == fw::ConfigError::too_many_features);
  CHECK(fw::make_layout(c).error == fw::ConfigError::too_many_features);
  c.subset_sizes = fw::subset_bits({4});  // 15 families of 2^20 tilings each: over the cap too
  CHECK(fw::coder_size(c).error == fw::ConfigError::too_many_features);
  c.subset_sizes = fw::subset_bits({1, 2});  // 6 * 32 + 15 * 1,024 = 15,552 features
  CHECK(fw::coder_size(c).active == 15552u);
  CHECK(std::strlen(fw::to_string(fw::ConfigError::too_many_features)) > 1);
}

TEST_CASE("every tiling writes one in-range index; weights are unit-norm") {
  const learn::TileCoder coder(fw::kPaperConfig);
  fw::Rng rng(11);
  for (int i = 0; i < 500; ++i) {
    const fw::Observation o{rng.uniform(-5, 40), rng.uniform(-3, 25), rng.uniform(-12, 12),
                            rng.uniform(-12, 12), rng.uniform(-20, 20), rng.uniform(-3, 3)};
    for (std::uint32_t h : encode(coder, o)) REQUIRE(h < coder.layout().table_size);
  }
  const std::vector<double> w = coder.feature_weights();
  REQUIRE(w.size() == 2300);
  double sq = 0, sum = 0;
  for (double v : w) {
    sq += v * v;
    sum += v;
  }
  CHECK_THAT(sq, WithinAbs(1.0, 1e-12));
  CHECK_THAT(sum, WithinAbs(24.060300733, 1e-9));
  CHECK_THAT(coder.weights().sum, WithinAbs(24.060300733, 1e-9));
  for (std::int32_t f = 0; f < 22; ++f) {
    const double n = coder.layout().families[static_cast<std::size_t>(f)].tilings;
    CHECK_THAT(coder.weights().weight[static_cast<std::size_t>(f)], WithinRel(1.0 / std::sqrt(22.0 * n), 1e-14));
  }
  fw::TileCoderConfig flat = fw::kPaperConfig;
  flat.exponent = 0.0;
  for (double v : learn::TileCoder(flat).feature_weights()) CHECK_THAT(v, WithinRel(1.0 / std::sqrt(2300.0), 1e-14));
  fw::TileCoderConfig other = fw::kPaperConfig;
  other.exponent = 0.3;  // the portable pow path
  const learn::TileCoder oc(other);
  double sq2 = 0;
  for (double v : oc.feature_weights()) sq2 += v * v;
  CHECK_THAT(sq2, WithinAbs(1.0, 1e-12));
  CHECK_THAT(oc.weights().weight[0] / oc.weights().weight[21], WithinRel(std::pow(2048.0 / 2.0, 0.3), 1e-12));
}

TEST_CASE("theta wraps every 2 pi; clamped variables saturate at their bounds") {
  const learn::TileCoder coder(fw::kPaperConfig);
  fw::Rng rng(5);
  for (int i = 0; i < 1000; ++i) {
    fw::Observation o{rng.uniform(0, 30), rng.uniform(0, 20), rng.uniform(-8, 8), rng.uniform(-8, 8),
                      rng.uniform(-3.1, 3.1), rng.uniform(-1.5, 1.5)};
    fw::Observation p = o;
    p[fw::kTheta] += 2 * M_PI;
    CHECK(encode(coder, o) == encode(coder, p));
    p[fw::kTheta] = o[fw::kTheta] - 4 * M_PI;
    CHECK(encode(coder, o) == encode(coder, p));
  }
  const fw::Observation base{12.0, 10.0, 0.5, -0.5, 0.1, 0.2};
  const auto& vars = fw::kPaperConfig.variables;
  for (int v : {fw::kX, fw::kY, fw::kVx, fw::kVy, fw::kOmega}) {
    fw::Observation beyond = base, at = base;
    beyond[static_cast<std::size_t>(v)] = vars[static_cast<std::size_t>(v)].hi + 50.0;
    at[static_cast<std::size_t>(v)] = vars[static_cast<std::size_t>(v)].hi;
    CHECK(encode(coder, beyond) == encode(coder, at));
    beyond[static_cast<std::size_t>(v)] = vars[static_cast<std::size_t>(v)].lo - 50.0;
    at[static_cast<std::size_t>(v)] = vars[static_cast<std::size_t>(v)].lo;
    CHECK(encode(coder, beyond) == encode(coder, at));
  }
}

TEST_CASE("nearby states share most coarse tiles") {
  const learn::TileCoder coder(fw::kPaperConfig);
  fw::Rng rng(8);
  int shared = 0, coarse = 0;
  for (int i = 0; i < 200; ++i) {
    fw::Observation a{rng.uniform(0, 30), rng.uniform(0, 20), rng.uniform(-8, 8), rng.uniform(-8, 8),
                      rng.uniform(-3, 3), rng.uniform(-1.5, 1.5)};
    fw::Observation b = a;
    for (double& v : b) v += 0.01;
    const auto ia = encode(coder, a), ib = encode(coder, b);
    for (std::size_t j = 0; j < 252; ++j) {  // the 1- and 2-variable families
      shared += ia[j] == ib[j];
      ++coarse;
    }
  }
  CHECK(shared > 0.97 * coarse);
}

TEST_CASE("a known state's tiles in every family match a hand computation") {
  // s = (12.3, 7.1, -1.3, 0.7, 0.4, -0.2). Per variable, offset k of n: floor((c - k w/n)/w) mod T.
  //   x:  q = 2.46   -> k=0: 2, k=1: floor(1.96) = 1                         (T = 7)
  //   y:  q = 1.42   -> 1, floor(0.92) = 0                                    (T = 5)
  //   vx: q = -0.65  -> -1, -1, -2, -2 -> 8, 8, 7, 7                          (T = 9)
  //   vy: q = 0.35   -> 0, 0, -1, -1 -> 0, 0, 8, 8                            (T = 9)
  //   th: q = 0.2546 -> 0 for k <= 2 (k/8 <= 0.2546), else -1 -> 3            (T = 4)
  //   w:  q = -0.382 -> -1 for k <= 2 (0.618 >= k/4), k = 3: -2 -> 6,6,6,5    (T = 7)
  const std::vector<std::vector<int>> tile = {
      {2, 1}, {1, 0}, {8, 8, 7, 7}, {0, 0, 8, 8}, {0, 0, 0, 3, 3, 3, 3, 3}, {6, 6, 6, 5}};
  const int T[] = {7, 5, 9, 9, 4, 7};
  const learn::TileCoder coder(fw::kPaperConfig);
  const auto idx = encode(coder, {12.3, 7.1, -1.3, 0.7, 0.4, -0.2});

  // Families in order: 1-subsets, 2-subsets, the 6-subset; tilings row-major, first variable slowest;
  // raw index row-major over tile indices; each tiling's block after all earlier tilings' tiles.
  std::vector<std::vector<int>> families;
  for (int a = 0; a < 6; ++a) families.push_back({a});
  for (int a = 0; a < 6; ++a)
    for (int b = a + 1; b < 6; ++b) families.push_back({a, b});
  families.push_back({0, 1, 2, 3, 4, 5});
  std::uint64_t block = 0;
  std::size_t feature = 0;
  for (const auto& fam : families) {
    std::size_t tilings = 1;
    std::uint64_t tiles = 1;
    for (int v : fam) {
      tilings *= tile[static_cast<std::size_t>(v)].size();
      tiles *= static_cast<std::uint64_t>(T[v]);
    }
    for (std::size_t t = 0; t < tilings; ++t, ++feature, block += tiles) {
      std::size_t rest = t;
      std::vector<std::size_t> offset(fam.size());
      for (std::size_t i = fam.size(); i-- > 0;) {
        const std::size_t n = tile[static_cast<std::size_t>(fam[i])].size();
        offset[i] = rest % n;
        rest /= n;
      }
      std::uint64_t raw = 0;
      for (std::size_t i = 0; i < fam.size(); ++i)
        raw = raw * static_cast<std::uint64_t>(T[fam[i]]) + static_cast<std::uint64_t>(tile[static_cast<std::size_t>(fam[i])][offset[i]]);
      raw += block;
      const std::uint64_t hashed = (raw * 2654435761ULL) % (1ULL << 20);
      INFO("feature " << feature);
      REQUIRE(idx[feature] == hashed);
    }
  }
  CHECK(feature == 2300);
  CHECK(block == 162580216ULL);
}

TEST_CASE("non-finite and absurd inputs encode to defined, in-range indices with a status") {
  const learn::TileCoder coder(fw::kPaperConfig);
  const fw::Observation ok{12.0, 10.0, 0.5, -0.5, 0.1, 0.05};
  std::uint8_t status = 0;
  encode(coder, ok, &status);
  CHECK(status == fw::kEncodeOk);
  for (int v = 0; v < 6; ++v) {
    for (double bad : {NAN, INFINITY, -INFINITY}) {
      fw::Observation o = ok;
      o[static_cast<std::size_t>(v)] = bad;
      const auto idx = encode(coder, o, &status);
      CHECK((status & fw::kEncodeNonFinite) != 0);
      for (std::uint32_t h : idx) REQUIRE(h < (1u << 20));
    }
  }
  fw::Observation nan_theta = ok, zero_theta = ok;
  nan_theta[fw::kTheta] = NAN;
  zero_theta[fw::kTheta] = 0.0;
  CHECK(encode(coder, nan_theta) == encode(coder, zero_theta));  // NaN encodes as 0
  fw::Observation inf_x = ok, hi_x = ok;
  inf_x[fw::kX] = INFINITY;
  hi_x[fw::kX] = fw::kPaperConfig.variables[0].hi;
  CHECK(encode(coder, inf_x) == encode(coder, hi_x));  // +inf encodes as the bound
  fw::Observation huge = ok;
  huge[fw::kTheta] = 1e300;
  encode(coder, huge, &status);
  CHECK(status == fw::kEncodeOutOfRange);
  CHECK(encode(coder, huge) == encode(coder, zero_theta));
}

TEST_CASE("ring buffer: newest first, the oldest drops when full") {
  fw::RingBuffer<int, fw::kPaperLayout.trace_capacity> q;
  static_assert(decltype(q)::kCapacity == 11);
  CHECK(q.empty());
  for (int i = 0; i < 30; ++i) {
    q.push(i);
    CHECK(q.size() == static_cast<std::uint32_t>(std::min(i + 1, 11)));
    for (std::uint32_t k = 0; k < q.size(); ++k) CHECK(q[k] == i - static_cast<int>(k));
  }
  CHECK(q.full());
  q.clear();
  CHECK(q.empty());
  q.next() = 7;
  q.commit_push();
  CHECK(q[0] == 7);
  fw::RingBuffer<int, 1> one;
  one.push(1);
  one.push(2);
  CHECK(one.size() == 1);
  CHECK(one[0] == 2);
}

TEST_CASE("ring buffer: an index outside the entries reads the newest one, never past the storage") {
  fw::RingBuffer<int, 4> q;
  CHECK(&q[0] == &q[3]);  // empty: every index maps to the head slot
  for (int i = 0; i < 6; ++i) q.push(i);  // full, head wrapped: entries 5, 4, 3, 2
  for (std::uint32_t k : {4u, 5u, 7u, 100u, 0xFFFFFFFFu}) {
    CHECK(&q[k] == &q[0]);
    CHECK(q[k] == 5);
  }
  fw::RingIndex index(4);
  index.commit_push();
  index.commit_push();  // two entries, head at slot 2
  CHECK(index.slot(1) == 1);
  for (std::uint32_t k : {2u, 3u, 4u, 0x80000000u}) CHECK(index.slot(k) == index.slot(0));
  for (std::uint32_t k = 0; k < 64; ++k) CHECK(index.slot(k) < index.capacity());
}

TEST_CASE("saturated states' tiles match a hand computation: the clamp bounds lie strictly inside, lo exactly 0") {
  // 1-subset families only (features 0..23): tiling k of variable v has raw index
  // block_v + k T_v + tile, block = 0, 14, 24, 60, 96, 128 (the tile counts of the earlier tilings).
  const learn::TileCoder coder(fw::kPaperConfig);
  const int T[] = {7, 5, 9, 9, 4, 7};
  const std::uint64_t block[] = {0, 14, 24, 60, 96, 128};
  auto check_one_variable_tiles = [&](const fw::Observation& o, const std::vector<std::vector<int>>& tile) {
    const auto idx = encode(coder, o);
    std::size_t feature = 0;
    for (int v = 0; v < 6; ++v) {
      for (std::size_t k = 0; k < tile[static_cast<std::size_t>(v)].size(); ++k, ++feature) {
        const std::uint64_t raw = block[v] + k * static_cast<std::uint64_t>(T[v]) + static_cast<std::uint64_t>(tile[static_cast<std::size_t>(v)][k]);
        INFO("variable " << v << " tiling " << k);
        CHECK(idx[feature] == (raw * 2654435761ULL) % (1ULL << 20));
      }
    }
    CHECK(feature == 24);
  };
  // Far above every bound: c = hi = w * base - 1e-8, so q is just below base (x: 5.999999998) and
  // every tiling sits on the last in-range tile (clamping at exactly w * base would put tiling 0 on
  // tile `base`, used by no in-range state). theta = 0.4 is never clamped: q = 0.2546.
  check_one_variable_tiles({1e3, 1e3, 100.0, 100.0, 0.4, 5.0},
                           {{5, 5}, {3, 3}, {3, 3, 3, 3}, {3, 3, 3, 3}, {0, 0, 0, 3, 3, 3, 3, 3}, {2, 2, 2, 2}});
  // Far below: x and y clamp to exactly 0 (q = 0: tiling 0 on tile 0, the others on -1 mod T);
  // vx, vy, omega to -(w * base - 1e-8): q just above -base, so tiling 0 on -base and the rest on
  // -base - 1, mod T. theta = -0.4: q = -0.2546, m = -1, j = 5.
  check_one_variable_tiles({-1e3, -1e3, -100.0, -100.0, -0.4, -5.0},
                           {{0, 6}, {0, 4}, {5, 4, 4, 4}, {5, 4, 4, 4}, {3, 3, 3, 3, 3, 3, 2, 2}, {4, 3, 3, 3}});
}

TEST_CASE("the table is hashed only when it is smaller than the raw count: equal sizes stay unhashed") {
  // One offset per variable and 16 + 16 + 8 + 8 + 8 + 8 = 64 = 2^6 raw features.
  fw::TileCoderConfig c = fw::kPaperConfig;
  const std::int32_t tiles[] = {16, 16, 8, 8, 8, 8};
  for (int v = 0; v < 6; ++v) {
    c.variables[static_cast<std::size_t>(v)].tiles = tiles[v];
    c.variables[static_cast<std::size_t>(v)].offsets = 1;
  }
  c.subset_sizes = fw::subset_bits({1});
  c.hash_bits = 6;
  const learn::TileCoder equal(c);
  REQUIRE(equal.layout().raw_total == 64);
  CHECK(!equal.layout().hashed);
  CHECK(equal.layout().table_size == 64);
  // Unhashed: the indices are the raw ones, block + tile.
  const auto idx = encode(equal, {12.3, 7.1, -1.3, 0.7, 0.4, -0.2});
  const std::vector<std::uint32_t> expected = {0 + 2, 16 + 1, 32 + (-1 + 8), 40 + 0, 48 + 0, 56 + (-1 + 8)};
  CHECK(idx == expected);
  c.hash_bits = 5;  // one bit fewer: hashed into 32 rows
  const learn::TileCoder smaller(c);
  CHECK(smaller.layout().hashed);
  CHECK(smaller.layout().table_size == 32);
  const auto hashed = encode(smaller, {12.3, 7.1, -1.3, 0.7, 0.4, -0.2});
  for (std::size_t i = 0; i < 6; ++i) CHECK(hashed[i] == (expected[i] * 2654435761ULL) % 32);
}

TEST_CASE("a wrapping variable exactly 2^30 tile widths from 0 is still reduced; one ulp beyond is out of range") {
  const learn::TileCoder coder(fw::kPaperConfig);
  const double w = fw::kPaperConfig.variables[fw::kTheta].width;
  fw::Observation o{12.0, 10.0, 0.5, -0.5, 0x1.0p30 * w, 0.05};  // q = 2^30 exactly: tile 2^30 mod 4 = 0
  fw::Observation zero = o;
  zero[fw::kTheta] = 0.0;
  std::uint8_t status = 0xFF;
  const auto at = encode(coder, o, &status);
  CHECK(status == fw::kEncodeOk);
  CHECK(at == encode(coder, zero));
  o[fw::kTheta] = std::nextafter(o[fw::kTheta], INFINITY);
  encode(coder, o, &status);
  CHECK(status == fw::kEncodeOutOfRange);
  o[fw::kTheta] = -0x1.0p30 * w;
  encode(coder, o, &status);
  CHECK(status == fw::kEncodeOk);
}

TEST_CASE("a ring index asked for no capacity holds one entry") {
  // The learner sizes its queues at run time; 0 must not make an index whose slots run off.
  fw::RingIndex index(0);
  CHECK(index.capacity() == 1);
  for (int i = 0; i < 3; ++i) {
    CHECK(index.next_slot() == 0);
    index.commit_push();
    CHECK(index.size() == 1);
    CHECK(index.slot(0) == 0);
  }
}

TEST_CASE("NaN encodes as 0 in a clamped variable whose range is not [0, ...]") {
  // vx's range is [-8, 8]: NaN as its lower bound would be another state than NaN as 0.
  const learn::TileCoder coder(fw::kPaperConfig);
  const fw::Observation zero{12.0, 10.0, 0.0, -0.5, 0.1, 0.0};
  for (int v : {fw::kVx, fw::kOmega}) {
    fw::Observation nan = zero;
    nan[static_cast<std::size_t>(v)] = NAN;
    std::uint8_t status = 0;
    CHECK(encode(coder, nan, &status) == encode(coder, zero));
    CHECK(status == fw::kEncodeNonFinite);
  }
}

TEST_CASE("validation at the rules' edges: lambda 0, a wrapping variable's unused range") {
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.lambda = 0.0;  // [0, 1]: one-step updates
  CHECK(fw::validate(c) == fw::ConfigError::ok);
  // A wrapping variable's lo and hi are never clamped to: any finite, ordered pair is valid, even
  // beyond 2^30 tile widths (the limit is for clamped variables).
  c = fw::kPaperConfig;
  c.variables[fw::kTheta].lo = -1e12;
  c.variables[fw::kTheta].hi = 1e12;
  CHECK(fw::validate(c) == fw::ConfigError::ok);
  c.variables[fw::kTheta].wraps = false;
  CHECK(fw::validate(c) == fw::ConfigError::bad_range);
}

TEST_CASE("a layout's trace capacity decays with gamma * lambda, not lambda alone") {
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.gamma = 0.9;  // gamma * lambda = 0.675: ceil(log(0.05) / log(0.675)) = 8 (lambda alone: 11)
  CHECK(fw::make_layout(c).trace_capacity == 8);
  CHECK(fw::make_layout(c).trace_capacity == fw::trace_capacity(0.9 * 0.75, 0.05));
}

TEST_CASE("a wrapping variable beyond the reducible range encodes as 0 with any tile count") {
  // With 4 tiles (the paper's theta) an unreduced q happens to give 0's tiles on x86 (the int32
  // conversion saturates to -2^31, a multiple of 4); with 3 it would not.
  fw::TileCoderConfig c = fw::kPaperConfig;
  c.variables[fw::kTheta].tiles = 3;
  const learn::TileCoder coder(c);
  const fw::Observation zero{12.0, 10.0, 0.5, -0.5, 0.0, 0.05};
  for (double huge : {1e300, -1e300, 0x1.0p40}) {
    fw::Observation o = zero;
    o[fw::kTheta] = huge;
    std::uint8_t status = 0;
    CHECK(encode(coder, o, &status) == encode(coder, zero));
    CHECK(status == fw::kEncodeOutOfRange);
  }
}

TEST_CASE("family powers of 0, 1/2 and 1 are exact: 1, 1/sqrt(n) and 1/n, bit for bit") {
  // The paper's p = 0.5 is computed with the correctly rounded sqrt, not exp(-p log n), so that
  // every build gets the same weights without relying on the portable exp and log for it.
  int differs_from_exp_log = 0;
  for (std::uint32_t n = 1; n <= 4096; ++n) {
    INFO("n = " << n);
    const double d = static_cast<double>(n);
    REQUIRE(fw::family_power(n, 0.5) == 1.0 / std::sqrt(d));
    REQUIRE(fw::family_power(n, 1.0) == 1.0 / d);
    REQUIRE(fw::family_power(n, 0.0) == 1.0);
    differs_from_exp_log += fw::math::exp(-0.5 * fw::math::log(d)) != 1.0 / std::sqrt(d);
  }
  CHECK(differs_from_exp_log > 0);  // the shortcut matters: the general path rounds otherwise
}

TEST_CASE("subset lists: every size 0..6 once, whole numbers only, no empty item; format lists all seven") {
  CHECK(learn::parse_subsets("0,1,2,3,4,5,6") == 0x7F);
  CHECK(learn::format_subsets(0x7F) == "0,1,2,3,4,5,6");
  CHECK(learn::parse_subsets(learn::format_subsets(0x7F)) == 0x7F);
  CHECK(learn::parse_subsets("6") == fw::subset_bits({6}));
  for (const char* bad : {"1,", ",1", "1,,2", "1x", "2 ", " 2", "+2", "1.0", "6,6"}) {
    INFO(bad);
    CHECK_THROWS_AS(learn::parse_subsets(bad), std::invalid_argument);
  }
  CHECK_THROWS_WITH(learn::parse_subsets("1x"), Catch::Contains("'1x' is not a subset size 0..6"));
  CHECK_THROWS_WITH(learn::parse_subsets("2,6,2"), Catch::Contains("size 2 given twice"));
  CHECK_THROWS_WITH(learn::parse_subsets(""), Catch::Contains("empty list"));
}

TEST_CASE("make_config takes every coder option, not the paper's values") {
  learn::CoderOptions o;
  o.subsets = "0,3";
  o.exponent = 0.25;
  o.hash_bits = 12;
  o.lambda = 0.5;
  o.gamma = 0.9;
  o.threshold = 0.01;
  const fw::TileCoderConfig c = learn::make_config(o);
  CHECK(c.subset_sizes == fw::subset_bits({0, 3}));
  CHECK(c.exponent == 0.25);
  CHECK(c.hash_bits == 12);
  CHECK(c.lambda == 0.5);
  CHECK(c.gamma == 0.9);
  CHECK(c.threshold == 0.01);
  o.threshold = 1.0;
  CHECK_THROWS_WITH(learn::make_config(o), Catch::Contains(fw::to_string(fw::ConfigError::bad_threshold)));
  o.threshold = 0.01;
  o.gamma = 1.5;
  CHECK_THROWS_WITH(learn::make_config(o), Catch::Contains(fw::to_string(fw::ConfigError::bad_gamma)));
}

TEST_CASE("a coder's feature weights and families follow the families' tilings, in feature order") {
  const learn::TileCoder coder(with_subsets({0, 1, 6}));
  const std::vector<double> w = coder.feature_weights();
  const std::vector<std::int32_t> fam = coder.feature_families();
  REQUIRE(w.size() == coder.active());
  REQUIRE(fam.size() == coder.active());
  std::uint32_t at = 0;
  for (std::int32_t f = 0; f < coder.layout().family_count; ++f) {
    const auto& family = coder.layout().families[static_cast<std::size_t>(f)];
    CHECK(family.first_feature == at);
    for (std::uint32_t t = 0; t < family.tilings; ++t, ++at) {
      REQUIRE(fam[at] == f);
      REQUIRE(w[at] == coder.weights().weight[static_cast<std::size_t>(f)]);
    }
  }
  // The bias, the 1-subsets and the 6-subset weigh differently.
  CHECK(w.front() != w.back());
  CHECK(w[1] != w.back());
}
