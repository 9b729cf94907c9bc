// A correction to the soft-float double addition of GCC's libgcc for Arm (config/arm/ieee754-df.S,
// as shipped with arm-none-eabi-gcc 12.2), which cores without a double-precision FPU call for
// every double + and - (Cortex-M4F, M33 with a single-precision FPU, M3).
//
// The defect: when the operands have opposite signs and their exponents differ by exactly 33, the
// routine keeps one bit of the smaller operand below the result's last place and folds the other 32
// into a sticky bit. If the difference then needs a one-bit normalisation (the larger operand is
// within 2^-33 of a power of two, as 1.0 is), the rounding bit is lost and the result is truncated
// instead of rounded: about half of such cases are one unit in the last place too low.
// target_arith (tests/golden/arith.txt) finds it as the groups add33 and sub33.
//
// exact_opposite_sum_shift33 computes that case exactly, in integers; soft_double.cpp routes
// __aeabi_dadd/dsub/drsub and their GNU aliases __adddf3/__subdf3 through it (link with --wrap, see
// lander_fw's CMake), everything else goes to libgcc as before.
#pragma once
#include <bit>
#include <cstdint>

namespace lander::fw::soft_double {

inline constexpr std::uint64_t kSign = 1ULL << 63;
inline constexpr std::uint64_t kMantissa = (1ULL << 52) - 1;

// The cheap test on the high words alone: opposite signs and effective exponents 33 apart (NaN and
// infinity pass here and are refused by exact_opposite_sum_shift33).
constexpr bool opposite_shift33(std::uint32_t hi_a, std::uint32_t hi_b) {
  if (((hi_a ^ hi_b) >> 31) == 0) return false;
  const int ea = static_cast<int>((hi_a >> 20) & 0x7FF);
  const int eb = static_cast<int>((hi_b >> 20) & 0x7FF);
  const int d = (ea == 0 ? 1 : ea) - (eb == 0 ? 1 : eb);
  return d == 33 || d == -33;
}

// If a + b (IEEE 754 bit patterns) has operands of opposite signs, both finite, whose effective
// exponents (a subnormal counts as exponent 1) differ by exactly 33, sets `sum` to the correctly
// rounded sum (round to nearest even) and returns true; otherwise returns false.
constexpr bool exact_opposite_sum_shift33(std::uint64_t a, std::uint64_t b, std::uint64_t& sum) {
  if (((a ^ b) & kSign) == 0) return false;
  if ((a & ~kSign) < (b & ~kSign)) {
    const std::uint64_t t = a;
    a = b;
    b = t;
  }
  const int ea = static_cast<int>((a >> 52) & 0x7FF);
  const int eb = static_cast<int>((b >> 52) & 0x7FF);
  if (ea == 0x7FF || eb == 0x7FF) return false;
  const int es = eb == 0 ? 1 : eb;
  if (ea - es != 33) return false;  // ea >= 34: the larger operand is normal
  const std::uint64_t large = (a & kMantissa) | (1ULL << 52);
  const std::uint64_t small = (b & kMantissa) | (eb == 0 ? 0 : 1ULL << 52);
  // r = large * 2^33 - small, in units of the smaller operand's last place: 85 or 86 bits, as hi:lo.
  std::uint64_t hi = large >> 31;
  std::uint64_t lo = large << 33;
  hi -= lo < small ? 1 : 0;
  lo -= small;
  const int drop = 11 + std::bit_width(hi);  // bits below the result's 53: 32 or 33
  std::uint64_t q = (hi << (64 - drop)) | (lo >> drop);
  const std::uint64_t rest = lo & ((1ULL << drop) - 1);
  const std::uint64_t half = 1ULL << (drop - 1);
  if (rest > half || (rest == half && (q & 1) != 0)) ++q;
  // q carries the hidden bit (and, after rounding up to 2^53, the carry into the exponent).
  sum = (a & kSign) + (static_cast<std::uint64_t>(es + drop - 1) << 52) + q;
  return true;
}

}  // namespace lander::fw::soft_double
