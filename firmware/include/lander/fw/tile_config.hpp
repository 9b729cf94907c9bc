// The tile coder's configuration (SPEC 3) as a constant-expression type, and everything derived
// from it at compile time: the families, the feature counts, the hashed table size and the
// eligibility-trace capacity. Learner and controller both derive their layout from here.
#pragma once
#include <array>
#include <bit>
#include <cstdint>

#include "lander/fw/math.hpp"

namespace lander::fw {

inline constexpr int kVariables = 6;  // x, y, vx, vy, theta, omega
inline constexpr int kMaxFamilies = 64;  // every subset of the six variables
inline constexpr int kMaxOffsets = 32;
inline constexpr std::int32_t kMaxTiles = 1 << 16;
inline constexpr std::int32_t kMaxHashBits = 30;
// Features per state, over all families: far above the paper's 2,300, and low enough that no count
// of a valid configuration (active, raw tiles) can overflow its integer.
inline constexpr std::uint32_t kMaxActive = 1u << 20;
inline constexpr std::uint32_t kHashMultiplier = 2654435761u;  // Knuth's multiplicative hash
// A clamped variable's range must lie within this many tile widths of 0, so that the encoder's
// floor(c / width) is a finite number that fits an int32 (a tiny width made it infinite: UB).
inline constexpr double kMaxClampTurns = 0x1.0p30;
// An episode has at most 1,200 ordinary decisions plus the timeout update, so a queue this long
// already holds the whole episode: it is the exact accumulating trace (used when gamma*lambda = 1).
inline constexpr std::int32_t kMaxTraceCapacity = 1201;

inline constexpr const char* kVariableNames[kVariables] = {"x", "y", "vx", "vy", "theta", "omega"};

struct VariableSpec {
  double width;          // tile width
  std::int32_t tiles;    // tiles per tiling along this variable
  std::int32_t offsets;  // number of offset tilings along this variable
  double lo;             // clamp range (unused when the variable wraps, but finite, lo <= hi)
  double hi;
  bool wraps;            // wraps every tiles * width (theta)
};

struct TileCoderConfig {
  std::array<VariableSpec, kVariables> variables;
  std::uint8_t subset_sizes;  // bit n set: every subset of n variables (n = 0 adds one bias tiling)
  double exponent;            // tilings of a family of n tilings are weighted n^-exponent
  std::int32_t hash_bits;     // hashed table of 2^hash_bits entries (unless the raw count is smaller)
  double lambda;              // trace decay and cut-off
  double gamma;
  double threshold;
};

constexpr std::uint8_t subset_bits(std::initializer_list<int> sizes) {
  std::uint8_t bits = 0;
  for (int s : sizes) bits = static_cast<std::uint8_t>(bits | (1u << s));
  return bits;
}

// The paper's configuration (Table 1; SPEC 3 and 4). Upper clamp bounds lie 1e-8 inside the range.
inline constexpr TileCoderConfig kPaperConfig{
    {{
        {5.0, 7, 2, 0.0, 30.0 - 1e-8, false},
        {5.0, 5, 2, 0.0, 20.0 - 1e-8, false},
        {2.0, 9, 4, -(8.0 - 1e-8), 8.0 - 1e-8, false},
        {2.0, 9, 4, -(8.0 - 1e-8), 8.0 - 1e-8, false},
        {math::kPi / 2, 4, 8, 0.0, 0.0, true},
        {math::kPi / 6, 7, 4, -(math::kPi / 2 - 1e-8), math::kPi / 2 - 1e-8, false},
    }},
    subset_bits({1, 2, 6}),
    0.5,
    20,
    0.75,
    1.0,
    0.05,
};

enum class ConfigError : std::uint8_t {
  ok = 0,
  bad_width,
  bad_tiles,
  bad_offsets,
  bad_range,
  bad_subsets,
  bad_exponent,
  bad_hash_bits,
  bad_lambda,
  bad_gamma,
  bad_threshold,
  too_many_tiles,
  too_many_features,
};

constexpr const char* to_string(ConfigError e) {
  switch (e) {
    case ConfigError::ok: return "ok";
    case ConfigError::bad_width: return "tile width must be finite and positive";
    case ConfigError::bad_tiles: return "tile count must be in [1, 65536]";
    case ConfigError::bad_offsets: return "offset count must be in [1, 32]";
    case ConfigError::bad_range: return "clamp range must be finite with lo <= hi, within 2^30 tile widths of 0";
    case ConfigError::bad_subsets: return "subset sizes must be a non-empty set of 0..6";
    case ConfigError::bad_exponent: return "weighting exponent must be finite and in [-8, 8]";
    case ConfigError::bad_hash_bits: return "hash bits must be in [1, 30]";
    case ConfigError::bad_lambda: return "lambda must be in [0, 1]";
    case ConfigError::bad_gamma: return "gamma must be in [0, 1]";
    case ConfigError::bad_threshold: return "trace threshold must be in (0, 1)";
    case ConfigError::too_many_tiles: return "a tiling has 2^32 or more tiles";
    case ConfigError::too_many_features: return "a state has more than 2^20 active features";
  }
  return "unknown";
}

namespace detail {

// x = mantissa * 2^exponent exactly, for finite x > 0.
struct Dyadic {
  std::uint64_t mantissa;
  std::int32_t exponent;
};
constexpr Dyadic decompose(double x) {
  const auto bits = std::bit_cast<std::uint64_t>(x);
  const auto biased = static_cast<std::int32_t>((bits >> 52) & 0x7FF);
  const std::uint64_t frac = bits & 0x000FFFFFFFFFFFFFULL;
  if (biased == 0) return {frac, -1074};
  return {frac | (1ULL << 52), biased - 1075};
}

// Unsigned big integer with 24-bit limbs, just enough for exact powers of a 53-bit mantissa.
// Multiplication works in place (24-bit limbs keep every partial sum inside 64 bits), which keeps
// compile-time evaluation cheap.
struct BigUint {
  static constexpr int kLimbBits = 24;
  static constexpr std::uint64_t kLimbMask = (1u << kLimbBits) - 1;
  static constexpr int kLimbs = (53 * kMaxTraceCapacity) / kLimbBits + 4;
  std::array<std::uint32_t, kLimbs> limb{};
  int size = 0;  // limbs in use (no leading zero limbs)

  constexpr void mul_small(std::uint64_t m) {  // m < 2^53 = three 24-bit digits
    const std::uint64_t m0 = m & kLimbMask;
    const std::uint64_t m1 = (m >> kLimbBits) & kLimbMask;
    const std::uint64_t m2 = m >> (2 * kLimbBits);
    std::uint64_t carry = 0;
    std::uint64_t prev1 = 0;
    std::uint64_t prev2 = 0;
    const int n = size + 3 < kLimbs ? size + 3 : kLimbs;
    for (int i = 0; i < n; ++i) {
      const std::uint64_t cur = i < size ? limb[static_cast<std::size_t>(i)] : 0;
      const std::uint64_t v = cur * m0 + prev1 * m1 + prev2 * m2 + carry;
      limb[static_cast<std::size_t>(i)] = static_cast<std::uint32_t>(v & kLimbMask);
      carry = v >> kLimbBits;
      prev2 = prev1;
      prev1 = cur;
    }
    size = n;
    while (size > 0 && limb[static_cast<std::size_t>(size - 1)] == 0) --size;
  }
  constexpr int bit_length() const {
    if (size == 0) return 0;
    return kLimbBits * (size - 1) + static_cast<int>(std::bit_width(limb[static_cast<std::size_t>(size - 1)]));
  }
  constexpr bool bit(int i) const {
    const int l = i / kLimbBits;
    return l < size && ((limb[static_cast<std::size_t>(l)] >> (i % kLimbBits)) & 1u) != 0;
  }
};

// Exact test of a^L <= b (a, b > 0 finite doubles) by integer arithmetic.
constexpr bool power_at_most(Dyadic a, std::int32_t power, Dyadic b) {
  BigUint p;
  p.limb[0] = 1;
  p.size = 1;
  for (std::int32_t i = 0; i < power; ++i) p.mul_small(a.mantissa);
  // Compare p * 2^(a.exponent*power) with b.mantissa * 2^b.exponent: shift both to integers.
  const std::int64_t shift = static_cast<std::int64_t>(a.exponent) * power - b.exponent;
  // lhs = p * 2^shift, rhs = b.mantissa (if shift >= 0); else lhs = p, rhs = b.mantissa * 2^-shift.
  const int b_bits = static_cast<int>(std::bit_width(b.mantissa));
  const std::int64_t lhs_bits = p.bit_length() + (shift > 0 ? shift : 0);
  const std::int64_t rhs_bits = b_bits + (shift < 0 ? -shift : 0);
  if (lhs_bits != rhs_bits) return lhs_bits < rhs_bits;
  // Same bit length: compare from the top bit down.
  for (std::int64_t i = lhs_bits - 1; i >= 0; --i) {
    const std::int64_t pi = i - (shift > 0 ? shift : 0);
    const std::int64_t bi = i - (shift < 0 ? -shift : 0);
    const bool lb = pi >= 0 && p.bit(static_cast<int>(pi));
    const bool rb = bi >= 0 && bi < 64 && ((b.mantissa >> bi) & 1u) != 0;
    if (lb != rb) return rb;
  }
  return true;  // equal
}

}  // namespace detail

// L = ceil(log_decay(threshold)) = the least L >= 1 with decay^L <= threshold, decided exactly on
// the two doubles; capped at kMaxTraceCapacity (decay = 1 never falls below the threshold).
constexpr std::int32_t trace_capacity(double decay, double threshold) {
  if (!(decay > 0.0)) return 1;
  if (!(decay < 1.0)) return kMaxTraceCapacity;
  // A float estimate finds the candidate; the exact test settles it (round-off can only matter
  // at a near-tie, and the exact test costs more at compile time).
  double p = 1.0;
  std::int32_t guess = 0;
  while (p > threshold && guess < kMaxTraceCapacity) {
    p *= decay;
    ++guess;
  }
  const detail::Dyadic d = detail::decompose(decay);
  const detail::Dyadic t = detail::decompose(threshold);
  std::int32_t l = guess < 1 ? 1 : guess;
  while (l > 1 && detail::power_at_most(d, l - 1, t)) --l;
  while (l < kMaxTraceCapacity && !detail::power_at_most(d, l, t)) ++l;
  return l;
}

struct FamilyLayout {
  std::int32_t var_count = 0;
  std::array<std::int32_t, kVariables> vars{};     // variables of the family, in table order
  std::uint32_t tilings = 0;                      // product of the variables' offset counts
  std::uint32_t tiles_per_tiling = 0;             // product of the variables' tile counts
  std::uint64_t raw_base = 0;                     // raw index of the family's first tile
  std::uint32_t first_feature = 0;                // position of its first tiling in a feature vector
  std::array<std::uint32_t, kVariables> tile_stride{};    // row-major strides, first var most significant
  std::array<std::uint32_t, kVariables> tiling_stride{};  // tiling numbering, first var slowest
  // Hashing is multiplication mod 2^32, so it distributes over the raw index's terms: the encoder
  // adds premultiplied terms and masks once. (Multiplier 1 and an all-ones mask when not hashed.)
  std::uint32_t hashed_base = 0;
  std::array<std::uint32_t, kVariables> hashed_tile{};
  std::array<std::uint32_t, kVariables> hashed_tiling{};
};

struct Layout {
  ConfigError error = ConfigError::ok;
  TileCoderConfig config{};
  std::int32_t family_count = 0;
  std::array<FamilyLayout, kMaxFamilies> families{};
  std::uint32_t active = 0;     // features per state (= tilings)
  std::uint64_t raw_total = 0;  // tiles over all tilings
  bool hashed = false;
  std::uint32_t table_size = 0;
  std::uint32_t index_mask = 0;
  std::int32_t trace_capacity = 0;
  std::int32_t max_offsets = 0;

  constexpr bool ok() const { return error == ConfigError::ok; }
};

constexpr ConfigError validate(const TileCoderConfig& c) {
  for (const VariableSpec& v : c.variables) {
    if (!(v.width > 0.0) || !math::is_finite(v.width)) return ConfigError::bad_width;
    if (v.tiles < 1 || v.tiles > kMaxTiles) return ConfigError::bad_tiles;
    if (v.offsets < 1 || v.offsets > kMaxOffsets) return ConfigError::bad_offsets;
    // A wrapping variable's range is unused, but must still be numbers (it is fingerprinted and shown).
    if (!math::is_finite(v.lo) || !math::is_finite(v.hi) || !(v.lo <= v.hi)) return ConfigError::bad_range;
    // Scaling by a power of two is exact (or overflows to +inf, which bounds nothing).
    if (!v.wraps && !(math::abs(v.lo) <= kMaxClampTurns * v.width && math::abs(v.hi) <= kMaxClampTurns * v.width))
      return ConfigError::bad_range;
  }
  if (c.subset_sizes == 0 || c.subset_sizes >= (1u << (kVariables + 1))) return ConfigError::bad_subsets;
  if (!math::is_finite(c.exponent) || c.exponent < -8.0 || c.exponent > 8.0) return ConfigError::bad_exponent;
  if (c.hash_bits < 1 || c.hash_bits > kMaxHashBits) return ConfigError::bad_hash_bits;
  if (!(c.lambda >= 0.0 && c.lambda <= 1.0)) return ConfigError::bad_lambda;
  if (!(c.gamma >= 0.0 && c.gamma <= 1.0)) return ConfigError::bad_gamma;
  if (!(c.threshold > 0.0 && c.threshold < 1.0)) return ConfigError::bad_threshold;
  return ConfigError::ok;
}

// Calls fn(vars, size) for every family: subsets by size ascending, each size in lexicographic order
// of variable indices (SPEC 3). Stops early when fn returns false.
template <class Fn>
constexpr void for_each_family(const TileCoderConfig& c, Fn&& fn) {
  for (int size = 0; size <= kVariables; ++size) {
    if ((c.subset_sizes & (1u << size)) == 0) continue;
    std::array<int, kVariables> pick{};
    for (int i = 0; i < size; ++i) pick[static_cast<std::size_t>(i)] = i;
    while (true) {
      if (!fn(pick, size)) return;
      int i = size - 1;  // next combination in lexicographic order
      while (i >= 0 && pick[static_cast<std::size_t>(i)] == kVariables - size + i) --i;
      if (i < 0) break;
      ++pick[static_cast<std::size_t>(i)];
      for (int j = i + 1; j < size; ++j) pick[static_cast<std::size_t>(j)] = pick[static_cast<std::size_t>(j - 1)] + 1;
    }
  }
}

// The counts of a configuration without its family table (a few words instead of a Layout's
// 8 KiB): what a blob reader on a small stack needs.
struct CoderSize {
  ConfigError error = ConfigError::ok;
  std::int32_t family_count = 0;
  std::uint32_t active = 0;
  std::uint64_t raw_total = 0;
  bool hashed = false;
  std::uint32_t table_size = 0;
  constexpr bool ok() const { return error == ConfigError::ok; }
};

constexpr CoderSize coder_size(const TileCoderConfig& c) {
  CoderSize z;
  z.error = validate(c);
  if (!z.ok()) return z;
  for_each_family(c, [&](const std::array<int, kVariables>& vars, int size) {
    std::uint64_t tilings = 1, tiles = 1;
    for (int i = 0; i < size; ++i) {
      const VariableSpec& v = c.variables[static_cast<std::size_t>(vars[static_cast<std::size_t>(i)])];
      tilings *= static_cast<std::uint64_t>(v.offsets);
      tiles *= static_cast<std::uint64_t>(v.tiles);
      // Checked after every factor: six factors of up to 2^16 would wrap a 64-bit product to 0.
      if (tiles > 0xFFFFFFFFULL) {
        z.error = ConfigError::too_many_tiles;
        return false;
      }
    }
    if (z.active + tilings > kMaxActive) {
      z.error = ConfigError::too_many_features;
      return false;
    }
    ++z.family_count;
    z.active += static_cast<std::uint32_t>(tilings);
    z.raw_total += tilings * tiles;
    return true;
  });
  const std::uint64_t table = 1ULL << c.hash_bits;
  z.hashed = table < z.raw_total;
  z.table_size = static_cast<std::uint32_t>(z.hashed ? table : z.raw_total);
  return z;
}

constexpr Layout make_layout(const TileCoderConfig& c) {
  Layout L;
  L.config = c;
  const CoderSize size = coder_size(c);
  L.error = size.error;
  if (!L.ok()) return L;
  for (const VariableSpec& v : c.variables) L.max_offsets = v.offsets > L.max_offsets ? v.offsets : L.max_offsets;
  for_each_family(c, [&L, &c](const std::array<int, kVariables>& vars, int count) {
    FamilyLayout& f = L.families[static_cast<std::size_t>(L.family_count++)];
    f.var_count = count;
    f.tilings = 1;
    f.tiles_per_tiling = 1;
    for (int i = 0; i < count; ++i) {
      const VariableSpec& v = c.variables[static_cast<std::size_t>(vars[static_cast<std::size_t>(i)])];
      f.vars[static_cast<std::size_t>(i)] = vars[static_cast<std::size_t>(i)];
      f.tilings *= static_cast<std::uint32_t>(v.offsets);
      f.tiles_per_tiling *= static_cast<std::uint32_t>(v.tiles);
    }
    std::uint32_t tile_stride = 1;
    std::uint32_t tiling_stride = 1;
    for (int i = count - 1; i >= 0; --i) {
      const VariableSpec& v = c.variables[static_cast<std::size_t>(f.vars[static_cast<std::size_t>(i)])];
      f.tile_stride[static_cast<std::size_t>(i)] = tile_stride;
      f.tiling_stride[static_cast<std::size_t>(i)] = tiling_stride;
      tile_stride *= static_cast<std::uint32_t>(v.tiles);
      tiling_stride *= static_cast<std::uint32_t>(v.offsets);
    }
    f.first_feature = L.active;
    f.raw_base = L.raw_total;
    L.active += f.tilings;
    L.raw_total += static_cast<std::uint64_t>(f.tilings) * f.tiles_per_tiling;
    return true;
  });
  L.hashed = size.hashed;
  L.table_size = size.table_size;
  L.index_mask = L.hashed ? static_cast<std::uint32_t>((1ULL << c.hash_bits) - 1) : 0xFFFFFFFFu;
  const std::uint32_t mult = L.hashed ? kHashMultiplier : 1u;
  for (int fi = 0; fi < L.family_count; ++fi) {
    FamilyLayout& f = L.families[static_cast<std::size_t>(fi)];
    f.hashed_base = static_cast<std::uint32_t>(f.raw_base) * mult;
    for (int i = 0; i < f.var_count; ++i) {
      const auto s = static_cast<std::size_t>(i);
      f.hashed_tile[s] = f.tile_stride[s] * mult;
      f.hashed_tiling[s] = f.tiling_stride[s] * f.tiles_per_tiling * mult;
    }
  }
  L.trace_capacity = trace_capacity(c.gamma * c.lambda, c.threshold);
  return L;
}

constexpr std::uint64_t max_family_tilings(const Layout& layout) {
  std::uint64_t m = 0;
  for (std::int32_t fi = 0; fi < layout.family_count; ++fi) {
    const std::uint64_t t = layout.families[static_cast<std::size_t>(fi)].tilings;
    m = t > m ? t : m;
  }
  return m;
}

// The paper's configuration, checked at compile time (SPEC 3).
inline constexpr Layout kPaperLayout = make_layout(kPaperConfig);
static_assert(kPaperLayout.ok());
static_assert(kPaperLayout.family_count == 22);
static_assert(kPaperLayout.active == 2300);
static_assert(kPaperLayout.raw_total == 162580216);
static_assert(kPaperLayout.hashed && kPaperLayout.table_size == (1u << 20));
static_assert(kPaperLayout.trace_capacity == 11);
static_assert(trace_capacity(0.5, 0.05) == 5 && trace_capacity(0.9, 0.05) == 29 && trace_capacity(0.0, 0.05) == 1);

}  // namespace lander::fw
