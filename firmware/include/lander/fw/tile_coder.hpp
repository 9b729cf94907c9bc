// The tile coder (SPEC 3): one observation -> its active features' hashed indices, in family and
// tiling order, plus the per-family feature weights. The one implementation used by the learner for
// training and by the frozen controller in flight. No heap, no exceptions, no virtual calls, and the
// same work for every input.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>

#include "lander/fw/tile_config.hpp"

namespace lander::fw {

using Observation = std::array<double, kVariables>;
enum : int { kX = 0, kY = 1, kVx = 2, kVy = 3, kTheta = 4, kOmega = 5 };

// Status bits of an encoding; 0 means every input was an ordinary finite number.
enum EncodeStatus : std::uint8_t {
  kEncodeOk = 0,
  kEncodeNonFinite = 1,   // NaN or infinity: NaN encodes as 0, +-inf as the clamp bound (0 if wrapping)
  kEncodeOutOfRange = 2,  // a wrapping variable beyond 2^30 tile widths from 0; encodes as 0
};

// A wrapping variable further than this many tile widths from 0 cannot be reduced exactly in int32.
inline constexpr double kMaxWrapTurns = 0x1.0p30;

// Tile index of every (variable, offset) pair: the only floor, divide and modulo work of an
// encoding. Every tiling's index is an integer combination of these (SPEC 3's two-stage rule).
struct VariableTiles {
  std::array<std::array<std::int32_t, kMaxOffsets>, kVariables> index;
};

inline std::uint8_t variable_tiles(const Layout& layout, const Observation& obs, VariableTiles& out) {
  std::uint8_t status = kEncodeOk;
  for (int v = 0; v < kVariables; ++v) {
    const VariableSpec& spec = layout.config.variables[static_cast<std::size_t>(v)];
    const double raw = obs[static_cast<std::size_t>(v)];
    const bool finite = math::is_finite(raw);
    // No ?: or || on anything that depends on the observation: where double comparisons are library
    // calls (Cortex-M4F) those compile to branches, and GCC for Arm branches on some integer ?: too.
    // Values are chosen by math::select(_i32), the status flags by arithmetic on the conditions.
    status = static_cast<std::uint8_t>(status | !finite * kEncodeNonFinite);
    double q;
    if (spec.wraps) {
      q = math::select(finite, raw, 0.0) / spec.width;
      const bool reducible = (q <= kMaxWrapTurns) & (q >= -kMaxWrapTurns);
      status = static_cast<std::uint8_t>(status | (!reducible & finite) * kEncodeOutOfRange);
      q = math::select(reducible, q, 0.0);
    } else {
      double c = math::select(math::is_nan(raw), 0.0, raw);
      c = math::select(c < spec.lo, spec.lo, c);
      c = math::select(c > spec.hi, spec.hi, c);
      q = c / spec.width;
    }
    const double m = std::floor(q);
    const auto j = static_cast<std::int32_t>(std::floor((q - m) * spec.offsets));
    const auto mi = static_cast<std::int32_t>(m);
    for (std::int32_t k = 0; k < spec.offsets; ++k) {
      // Tiling k of n sits k/n of a tile further: it uses m for k <= j, m - 1 beyond; then mod T.
      std::int32_t r = (mi - math::select_i32(k > j, 1, 0)) % spec.tiles;
      r += math::select_i32(r < 0, spec.tiles, 0);
      out.index[static_cast<std::size_t>(v)][static_cast<std::size_t>(k)] = r;
    }
  }
  return status;
}

namespace detail {

// One expansion level: out[i*N + k] = (out[i] + term[k]) & mask for i < filled, in place from the
// back (so the first variable ends up slowest). N is a constant in the common cases, so the k loop
// unrolls and term[] stays in registers.
template <std::uint32_t N>
inline void expand_level(std::uint32_t* out, std::uint32_t filled, const std::uint32_t* term, std::uint32_t mask) {
  std::uint32_t t[N];
  for (std::uint32_t k = 0; k < N; ++k) t[k] = term[k];
  for (std::uint32_t i = filled; i-- > 0;) {
    const std::uint32_t base = out[i];
    std::uint32_t* dst = out + i * N;
    for (std::uint32_t k = N; k-- > 0;) dst[k] = (base + t[k]) & mask;
  }
}

inline void expand_level_any(std::uint32_t* out, std::uint32_t filled, std::uint32_t n, const std::uint32_t* term,
                             std::uint32_t mask) {
  for (std::uint32_t i = filled; i-- > 0;) {
    const std::uint32_t base = out[i];
    std::uint32_t* dst = out + i * n;
    for (std::uint32_t k = n; k-- > 0;) dst[k] = (base + term[k]) & mask;
  }
}

inline void expand(std::uint32_t* out, std::uint32_t filled, std::uint32_t n, const std::uint32_t* term,
                   std::uint32_t mask) {
  switch (n) {
    case 1: expand_level<1>(out, filled, term, mask); break;
    case 2: expand_level<2>(out, filled, term, mask); break;
    case 4: expand_level<4>(out, filled, term, mask); break;
    case 8: expand_level<8>(out, filled, term, mask); break;
    default: expand_level_any(out, filled, n, term, mask); break;
  }
}

}  // namespace detail

// Writes layout.active hashed indices to `indices`, family by family, tilings row-major over the
// family's offset indices (first variable slowest). Returns EncodeStatus bits.
inline std::uint8_t encode(const Layout& layout, const Observation& obs, std::uint32_t* indices) {
  VariableTiles tiles;
  const std::uint8_t status = variable_tiles(layout, obs, tiles);
  const std::uint32_t mask = layout.index_mask;
  for (std::int32_t fi = 0; fi < layout.family_count; ++fi) {
    const FamilyLayout& f = layout.families[static_cast<std::size_t>(fi)];
    std::uint32_t* out = indices + f.first_feature;
    out[0] = f.var_count == 0 ? f.hashed_base & mask : f.hashed_base;
    std::uint32_t filled = 1;
    // Variable by variable: each tiling's index is the family base plus one premultiplied term per
    // variable (hashing distributes over the sum); only the last pass applies the mask.
    for (std::int32_t pos = 0; pos < f.var_count; ++pos) {
      const auto p = static_cast<std::size_t>(pos);
      const std::int32_t var = f.vars[p];
      const auto n = static_cast<std::uint32_t>(layout.config.variables[static_cast<std::size_t>(var)].offsets);
      std::uint32_t term[kMaxOffsets];
      for (std::uint32_t k = 0; k < n; ++k) {
        const auto idx = static_cast<std::uint32_t>(tiles.index[static_cast<std::size_t>(var)][k]);
        term[k] = f.hashed_tile[p] * idx + f.hashed_tiling[p] * k;
      }
      detail::expand(out, filled, n, term, pos + 1 == f.var_count ? mask : 0xFFFFFFFFu);
      filled *= n;
    }
  }
  return status;
}

// Per-family feature weights: n^-p for a family of n tilings, scaled so the feature vector has unit
// L2 norm; `sum` is the L1 norm (the same for every state). Computed from +, -, *, /, sqrt and the
// portable exp/log only, so learner and controller (host or target) get the same bits.
struct FamilyWeights {
  std::array<double, kMaxFamilies> weight{};
  double sum = 0.0;
};

inline double family_power(std::uint32_t tilings, double exponent) {
  const double n = static_cast<double>(tilings);
  if (exponent == 0.0) return 1.0;
  if (exponent == 0.5) return 1.0 / __builtin_sqrt(n);
  if (exponent == 1.0) return 1.0 / n;
  return math::exp(-exponent * math::log(n));
}

inline FamilyWeights family_weights(const Layout& layout) {
  FamilyWeights w;
  double norm2 = 0.0;
  for (std::int32_t fi = 0; fi < layout.family_count; ++fi) {
    const FamilyLayout& f = layout.families[static_cast<std::size_t>(fi)];
    const double u = family_power(f.tilings, layout.config.exponent);
    w.weight[static_cast<std::size_t>(fi)] = u;
    norm2 += static_cast<double>(f.tilings) * (u * u);
  }
  const double norm = __builtin_sqrt(norm2);
  for (std::int32_t fi = 0; fi < layout.family_count; ++fi) {
    const FamilyLayout& f = layout.families[static_cast<std::size_t>(fi)];
    double& u = w.weight[static_cast<std::size_t>(fi)];
    u /= norm;
    w.sum += static_cast<double>(f.tilings) * u;
  }
  return w;
}

// N linear outputs at once, summed per family then weighted: the one summation order of the
// project (learner and controller agree bit for bit through it). read_at(j) returns
// std::array<double, N> for active feature j. The readers are taken by value: a closure reached
// through a reference is memory that the learner's atomic loads make gcc reload on every feature.
template <std::size_t N, class ReadAt>
std::array<double, N> linear_outputs_by_position(const Layout& layout, const FamilyWeights& weights, ReadAt read_at) {
  std::array<double, N> total{};
  for (std::int32_t fi = 0; fi < layout.family_count; ++fi) {
    const FamilyLayout& f = layout.families[static_cast<std::size_t>(fi)];
    std::array<double, N> acc{};
    // The bound read once (the learner's atomic loads would reload it every time). Unrolled: the
    // same additions in the same order, with a quarter of the loop overhead (the controller's
    // worst case on a Cortex-M7 drops by about 3,000 instructions).
    const std::uint32_t end = f.first_feature + f.tilings;
#pragma GCC unroll 4
    for (std::uint32_t j = f.first_feature; j < end; ++j) {
      const std::array<double, N> value = read_at(j);
      for (std::size_t o = 0; o < N; ++o) acc[o] += value[o];
    }
    const double w = weights.weight[static_cast<std::size_t>(fi)];
    for (std::size_t o = 0; o < N; ++o) total[o] += w * acc[o];
  }
  return total;
}

// sum_j table_o[h_j] f_j: read(index) returns std::array<double, N> of the row h_j = indices[j].
// Through the position form: gcc 12 then gives the Cortex-M7 step 478 fewer instructions in its
// worst case than a loop of its own over indices (measured; both forms sum in the same order).
template <std::size_t N, class Read>
std::array<double, N> linear_outputs(const Layout& layout, const FamilyWeights& weights,
                                     const std::uint32_t* indices, Read read) {
  return linear_outputs_by_position<N>(layout, weights, [read, indices](std::uint32_t j) { return read(indices[j]); });
}

}  // namespace lander::fw
