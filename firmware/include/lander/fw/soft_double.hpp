// Double-precision arithmetic in integers, for cores without a double-precision FPU (Cortex-M4F,
// M33 with a single-precision FPU, M3), where the compiler calls the run-time ABI's soft-float
// helpers (__aeabi_dadd, __aeabi_dmul, ...) for every double operation. soft_double.cpp routes
// those helpers here (lander_fw links with --wrap, see its CMake), in place of libgcc's.
//
// Why not libgcc's:
// - Its routines take early exits and normalisation loops whose length depends on the operands, so
//   a controller step built on them has no single instruction path (an M4F step varied by 9 %).
//   Every function here is straight-line: no branch depends on the operands' values. Selections
//   are masks, shifts are clamped to 0..63, and the division's Newton and correction steps and the
//   square root's digit loop run fixed counts. `target_soft_double_timing` counts each helper's
//   instructions over operands of every class and requires one count.
// - Its addition (arm-none-eabi-gcc 12.2, config/arm/ieee754-df.S) truncates instead of rounding
//   in about half of the sums whose operands have opposite signs and exponents exactly 33 apart and
//   whose difference loses its leading bit (target_arith's groups add33 and sub33).
//
// Every result is IEEE 754 binary64 (binary32 for to_float) rounded to nearest even, with gradual
// underflow, as x86-64 hardware computes it; tests/test_soft_double.cpp checks each function
// against the host's hardware bit for bit. NaN results are quiet; their sign and payload, which
// IEEE 754 leaves open, may differ from the hardware's. Conversions to integers truncate and
// saturate out of range as libgcc's do (NaN gives 0, unsigned conversions of negatives give 0),
// where C leaves the result undefined.
#pragma once
#include <cstdint>

namespace lander::fw::soft_double {

using u64 = std::uint64_t;
using u32 = std::uint32_t;
using i32 = std::int32_t;

inline constexpr u64 kSign = 1ULL << 63;
inline constexpr u64 kMantissa = (1ULL << 52) - 1;
inline constexpr u64 kExponent = 0x7FFULL << 52;
inline constexpr u64 kQuiet = 1ULL << 51;
inline constexpr u64 kDefaultNaN = kExponent | kQuiet;

namespace detail {

// Bits and masks, without comparisons the compiler could turn into branches.
constexpr u64 nonzero(u64 v) { return (v | (0 - v)) >> 63; }  // 1 if v != 0
constexpr u64 mask(u64 bit) { return 0 - bit; }               // all ones if bit is 1
constexpr u64 select(u64 m, u64 if_set, u64 if_clear) { return (if_set & m) | (if_clear & ~m); }
constexpr u64 less(u64 a, u64 b) { return ((~a & b) | (~(a ^ b) & (a - b))) >> 63; }  // a < b, unsigned
constexpr u32 negative(i32 v) { return static_cast<u32>(v) >> 31; }                   // 1 if v < 0
constexpr i32 max0(i32 v) { return v & (static_cast<i32>(negative(v)) - 1); }
constexpr u32 smaller(u32 a, u32 b) {  // both < 2^31
  return b ^ ((a ^ b) & (0u - negative(static_cast<i32>(a - b))));
}
constexpr u32 min63(u32 s) { return smaller(s, 63); }

// Count of leading zeros, 32 for 0: the Arm CLZ instruction, opaque to the optimiser (which
// otherwise knows what CLZ gives for 0 and branches on 0 to fold what follows).
constexpr u32 clz32(u32 x) {
#if defined(__arm__)
  if (!__builtin_is_constant_evaluated()) {
    u32 n;
    asm("clz %0, %1" : "=r"(n) : "r"(x));
    return n;
  }
#endif
  return x == 0 ? 32u : static_cast<u32>(__builtin_clz(x));
}
constexpr u32 clz64(u64 x) {
  const u32 hi = static_cast<u32>(x >> 32);
  const u32 hi_zero = static_cast<u32>(nonzero(hi)) ^ 1u;
  return clz32(hi) + (clz32(static_cast<u32>(x)) & (0u - hi_zero));
}

// x >> s for any s >= 0, with every bit shifted out ORed into bit 0 (the sticky bit). For s >= 63
// the result is x's top bit ORed with the sticky bit, which rounds as 0 does wherever it is used.
constexpr u64 shift_right_sticky(u64 x, u32 s) {
  const u32 c = min63(s);
  const u64 kept = x >> c;
  return kept | nonzero(x - (kept << c));
}

// The unpacked operand: significand with its hidden bit, and the effective biased exponent (a
// subnormal's is 1).
struct Unpacked {
  u64 significand;
  i32 exponent;
};
constexpr Unpacked unpack(u64 x) {
  const u64 e = (x >> 52) & 0x7FF;
  const u64 normal = nonzero(e);
  return {(x & kMantissa) | (normal << 52), static_cast<i32>(e + (normal ^ 1))};
}
// The same, normalised so that the significand's leading bit is bit 52 (subnormals shifted up and
// their exponent lowered; a zero significand stays zero).
constexpr Unpacked unpack_normalised(u64 x) {
  const Unpacked u = unpack(x);
  const u32 shift = (clz64(u.significand) - 11) & 63;
  return {u.significand << shift, u.exponent - static_cast<i32>(shift)};
}

// Classes, from 32-bit words (a 32-bit core's registers).
constexpr u32 nonzero32(u32 v) { return (v | (0u - v)) >> 31; }
constexpr u32 high(u64 x) { return static_cast<u32>(x >> 32); }
constexpr u32 low(u64 x) { return static_cast<u32>(x); }
constexpr u64 is_special(u64 x) { return nonzero32(((high(x) >> 20) & 0x7FF) ^ 0x7FF) ^ 1; }  // NaN or infinity
constexpr u64 is_nan(u64 x) {  // |x|'s high word above infinity's, with the low word's bits folded in
  return (0x7FF00000u - ((high(x) & 0x7FFFFFFF) | nonzero32(low(x)))) >> 31;
}
constexpr u64 is_inf(u64 x) { return nonzero32(((high(x) & 0x7FFFFFFF) ^ 0x7FF00000) | low(x)) ^ 1; }
constexpr u64 is_zero(u64 x) { return nonzero32((high(x) & 0x7FFFFFFF) | low(x)) ^ 1; }

// Rounds and packs sign · t · 2^(exponent - bias - 63), t normalised (bit 63 set), into a format
// with kFraction stored fraction bits and kExponentBits exponent bits: round to nearest even, gradual
// underflow, overflow to infinity. `sign` is 0 or 1.
// round_pack_normal takes an exponent >= 1 and t with bit 63 set, or exponent 1 and t < 2^63 for a
// subnormal result.
template <int kFraction, int kExponentBits>
constexpr u64 round_pack_normal(u64 sign, i32 exponent, u64 t) {
  constexpr i32 kMax = (1 << kExponentBits) - 1;
  constexpr int kDrop = 63 - kFraction;
  const u64 kept = t >> kDrop;  // the hidden bit (if any) and the fraction
  const u64 rest = t & ((1ULL << kDrop) - 1);
  const u64 up = (rest + ((1ULL << (kDrop - 1)) - 1) + (kept & 1)) >> kDrop;
  const u32 overflow_before = negative(kMax - 1 - exponent);  // exponent >= kMax
  const i32 clamped = exponent - ((exponent - kMax) & (0 - static_cast<i32>(overflow_before)));
  // The hidden bit adds one to the exponent field, and a carry out of rounding one more.
  const u64 packed = (static_cast<u64>(clamped - 1) << kFraction) + kept + up;
  const u64 overflow = overflow_before | (1 ^ less(packed >> kFraction, static_cast<u64>(kMax)));
  const u64 infinity = static_cast<u64>(kMax) << kFraction;
  return (sign << (kFraction + kExponentBits)) | select(mask(overflow), infinity, packed);
}
template <int kFraction, int kExponentBits>
constexpr u64 round_pack(u64 sign, i32 exponent, u64 t) {
  const i32 below = max0(1 - exponent);  // subnormal: shift down to exponent 1
  return round_pack_normal<kFraction, kExponentBits>(sign, exponent + below, shift_right_sticky(t, static_cast<u32>(below)));
}
constexpr u64 round_pack_double(u64 sign, i32 exponent, u64 t) { return round_pack<52, 11>(sign, exponent, t); }

}  // namespace detail

// a + b.
constexpr u64 add(u64 a, u64 b) {
  using namespace detail;
  const u64 swap = mask(less(a & ~kSign, b & ~kSign));
  const u64 x = select(swap, b, a);  // |x| >= |y|
  const u64 y = select(swap, a, b);
  const Unpacked ux = unpack(x);
  const Unpacked uy = unpack(y);
  const u64 subtract = (x ^ y) >> 63;
  const u64 big = ux.significand << 10;  // ten bits below the last place: guard, round, sticky
  const u64 small = shift_right_sticky(uy.significand << 10, static_cast<u32>(ux.exponent - uy.exponent));
  const u64 sum = big + ((small ^ mask(subtract)) + subtract);  // big - small when subtracting
  // Normalised, but not below exponent 1: a subnormal sum is exact, and packs as one.
  const u32 lz = clz64(sum);
  const u32 shift = smaller(lz, static_cast<u32>(ux.exponent));
  const u64 rounded = round_pack_normal<52, 11>(x >> 63, ux.exponent + 1 - static_cast<i32>(shift), sum << (shift & 63));
  const u64 zero = x & y & kSign;  // -0 only for (-0) + (-0)
  // Special operands: x, the larger magnitude, is the NaN or the infinity. Both special and of
  // opposite signs is inf - inf (invalid) or has a NaN: the default NaN either way.
  const u64 x_special = nonzero(static_cast<u64>(ux.exponent ^ 2047)) ^ 1;
  const u64 y_special = nonzero(static_cast<u64>(uy.exponent ^ 2047)) ^ 1;
  const u64 special = select(mask(y_special & subtract), kDefaultNaN, x | (kQuiet & mask(nonzero(x & kMantissa))));
  return select(mask(x_special), special, select(mask(nonzero(sum) ^ 1), zero, rounded));
}
constexpr u64 sub(u64 a, u64 b) { return add(a, b ^ kSign); }

// a × b.
constexpr u64 mul(u64 a, u64 b) {
  using namespace detail;
  const u64 sign = (a ^ b) >> 63;
  const Unpacked ua = unpack_normalised(a);
  const Unpacked ub = unpack_normalised(b);
  // The 106-bit product of two 53-bit significands, from 32-bit halves.
  const u64 a0 = ua.significand & 0xFFFFFFFF, a1 = ua.significand >> 32;
  const u64 b0 = ub.significand & 0xFFFFFFFF, b1 = ub.significand >> 32;
  const u64 low = a0 * b0;
  const u64 middle = a0 * b1 + a1 * b0;  // < 2^54
  const u64 lo = low + (middle << 32);
  const u64 hi = a1 * b1 + (middle >> 32) + less(lo, low);
  u64 t = (hi << 22) | (lo >> 42) | nonzero(lo & ((1ULL << 42) - 1));  // bit 63 or 62 set
  const u64 lz = (t >> 63) ^ 1;
  t <<= lz;
  const u64 rounded = round_pack_double(sign, ua.exponent + ub.exponent - 1022 - static_cast<i32>(lz), t);
  const u64 zero_operand = is_zero(a) | is_zero(b);
  const u64 special_operand = is_special(a) | is_special(b);
  // A NaN operand, or inf × 0: the default NaN; otherwise a special operand makes infinity.
  const u64 nan = is_nan(a) | is_nan(b) | zero_operand;
  const u64 special = select(mask(nan), kDefaultNaN, (sign << 63) | kExponent);
  return select(mask(special_operand), special, select(mask(zero_operand), sign << 63, rounded));
}

namespace detail {

// 2^63 / b for b in [2^31, 2^32), from below, within 2^-29.79 relative (all 2^31 values tried once;
// test_soft_double checks 10^6 and the ends): 1/D for D = b / 2^31 in [1, 2), from
// the linear estimate 24/17 - 8/17 D (relative error at most 1/17), then three Newton steps
// x += x (1 - D x), each squaring the error, in units of 2^-32. Unsigned arithmetic throughout;
// the signed quantities are read from their two's complement bits.
constexpr u64 reciprocal(u32 b) {
  constexpr u64 k24_17 = (24ULL << 32) / 17;
  constexpr u64 k16_17 = (16ULL << 32) / 17;
  u64 x = k24_17 - ((static_cast<u64>(b) * k16_17) >> 32);
  for (int i = 0; i < 3; ++i) {
    const u64 error = (1ULL << 63) - static_cast<u64>(b) * x;  // (1 - D x) 2^63, |.| < 2^59
    const u64 error_high = static_cast<u64>(static_cast<std::int64_t>(error) >> 32);
    x += static_cast<u64>(static_cast<std::int64_t>(x * error_high) >> 31);
  }
  return x;
}

// One quotient digit q = floor(n · 2^shift / m) and its remainder n · 2^shift - q m, for m in
// [2^52, 2^53), n < 2 m and x = reciprocal(m >> 21): estimated from n's top bits, then corrected
// by kCorrections steps of one unit either way. The estimate is within one: it is off the exact
// quotient by less than 2^28 (2^-29.79 + 2^-31) + 2^(21 + shift) / m < 0.3 before its floor
// (test_soft_double checks that one step suffices), so two steps leave one to spare. The
// remainders are below 2^55 in magnitude, so 64-bit arithmetic modulo 2^64 holds them exactly,
// however large n · 2^shift is.
struct Digit {
  u64 quotient;
  u64 remainder;
};
template <int kShift, int kCorrections>
constexpr Digit divide_digit(u64 n, u64 m, u64 x) {
  u64 q = ((n >> 21) * x) >> (63 - kShift);
  u64 r = (n << kShift) - q * m;
  for (int i = 0; i < kCorrections; ++i) {
    const u64 below = r >> 63;  // r < 0: q was too large
    r += m & mask(below);
    q -= below;
    const u64 above = ((r - m) >> 63) ^ 1;  // r >= m: q was too small
    r -= m & mask(above);
    q += above;
  }
  return {q, r};
}

// floor(ma · 2^55 / mb), 56 bits, and whether the division left a remainder: two 28-bit digits.
template <int kCorrections = 2>
constexpr Digit divide_significands(u64 ma, u64 mb) {
  const u64 x = reciprocal(static_cast<u32>(mb >> 21));
  const Digit high = divide_digit<27, kCorrections>(ma, mb, x);
  const Digit low = divide_digit<28, kCorrections>(high.remainder, mb, x);
  return {(high.quotient << 28) + low.quotient, low.remainder};
}

}  // namespace detail

// a / b.
constexpr u64 div(u64 a, u64 b) {
  using namespace detail;
  const u64 sign = (a ^ b) >> 63;
  const Unpacked ua = unpack_normalised(a);
  const Unpacked ub = unpack_normalised(b);
  // A zero divisor's significand as 1.0, so that the (discarded) quotient stays in range.
  const u64 mb = ub.significand | ((nonzero(ub.significand) ^ 1) << 52);
  const Digit d = divide_significands(ua.significand, mb);
  const u64 q = d.quotient, remainder = d.remainder;
  u64 t = (q << 8) | nonzero(remainder);  // bit 63 or 62 set (for nonzero operands)
  const u64 lz = (t >> 63) ^ 1;
  t <<= lz;
  const u64 rounded = round_pack_double(sign, ua.exponent - ub.exponent + 1023 - static_cast<i32>(lz), t);
  const u64 infinite = (sign << 63) | kExponent;
  const u64 zero = sign << 63;
  const u64 invalid = (is_zero(a) & is_zero(b)) | (is_inf(a) & is_inf(b));
  const u64 nan = is_nan(a) | is_nan(b) | invalid;
  // Otherwise: inf / x and x / 0 are infinite, x / inf and 0 / x are zero.
  const u64 to_infinity = is_inf(a) | is_zero(b);
  const u64 to_zero = is_inf(b) | is_zero(a);
  return select(mask(nan), kDefaultNaN, select(mask(to_infinity), infinite, select(mask(to_zero), zero, rounded)));
}

// The square root, correctly rounded.
constexpr u64 sqrt(u64 x) {
  using namespace detail;
  const Unpacked u = unpack_normalised(x);
  // x = m · 2^k with k = exponent - 1075; an odd k borrows a factor 2 into m, m < 2^54.
  const i32 k = u.exponent - 1075;
  const u64 odd = static_cast<u64>(k) & 1;
  // 55 result bits, two radicand bits an iteration: q = floor(sqrt(m · 2^56)), r = m · 2^56 - q².
  u64 radicand = (u.significand << odd) << 10;  // m's top bit pair at bits 63:62
  u64 q = 0, r = 0;
  for (int i = 0; i < 55; ++i) {
    r = (r << 2) | (radicand >> 62);
    radicand <<= 2;
    const u64 trial = (q << 2) | 1;
    const u64 difference = r - trial;  // both below 2^58: the sign bit is the borrow
    const u64 borrow = difference >> 63;
    r = difference + (trial & mask(borrow));
    q = (q << 1) | (borrow ^ 1);
  }
  const u64 t = (q << 9) | nonzero(r);  // q has bit 54 set
  const u64 rounded = round_pack_double(0, ((k - static_cast<i32>(odd)) >> 1) + 1049, t);
  const u64 invalid = is_nan(x) | ((x >> 63) & (is_zero(x) ^ 1));  // NaN, or below zero
  // +inf and ±0 are their own roots.
  return select(mask(invalid), kDefaultNaN, select(mask(is_inf(x) | is_zero(x)), x, rounded));
}

// The largest integer not above x.
constexpr u64 floor(u64 x) {
  using namespace detail;
  const i32 e = static_cast<i32>((x >> 52) & 0x7FF) - 1023;  // x's unbiased exponent
  const u64 negative_sign = x >> 63;
  // 0 <= e < 52: clear the fraction bits, and step a negative non-integer down by one unit.
  const u64 fraction = kMantissa >> (static_cast<u32>(max0(e)) & 63);
  const u64 truncated = x & ~fraction;
  const u64 stepped = truncated + ((fraction + 1) & mask(negative_sign & nonzero(x & fraction)));
  // |x| < 1: -0, +0 or -1; e >= 52 (integers, infinity, NaN): x itself, a NaN quietened.
  const u64 below_one = select(mask(negative_sign & (is_zero(x) ^ 1)), kSign | (1023ULL << 52), x & kSign);
  const u64 whole = x | (kQuiet & mask(is_nan(x)));
  return select(mask(negative(e)), below_one, select(mask(negative(51 - e)), whole, stepped));
}

// Integer to double: sign · magnitude.
constexpr u64 from_magnitude(u64 sign, u64 magnitude) {
  using namespace detail;
  const u32 lz = clz64(magnitude);
  const u64 rounded = round_pack_double(sign, 1023 + 63 - static_cast<i32>(lz), magnitude << (lz & 63));
  return rounded & mask(nonzero(magnitude));  // 0 converts to +0
}
namespace detail {
// sign · m · 2^scale for m < 2^32, which a double holds exactly: no rounding to do (0 gives ±0).
constexpr u64 pack_exact(u64 sign, i32 scale, u32 m) {
  const u32 lz = clz32(m);
  const u64 exponent = static_cast<u64>(scale + 1023 + 31 - static_cast<i32>(lz)) << 52;
  const u64 fraction = (static_cast<u64>(m) << ((21 + lz) & 63)) & kMantissa;
  return (sign << 63) | ((exponent | fraction) & mask(nonzero(m)));
}
}  // namespace detail
constexpr u64 from_int32(std::int32_t v) {
  const u32 sign = static_cast<u32>(v) >> 31;
  return detail::pack_exact(0, 0, (static_cast<u32>(v) ^ (0u - sign)) + sign) | (static_cast<u64>(sign) << 63);
}
constexpr u64 from_uint32(u32 v) { return detail::pack_exact(0, 0, v); }
constexpr u64 from_int64(std::int64_t v) {
  const u64 sign = static_cast<u64>(v) >> 63;
  return from_magnitude(sign, (static_cast<u64>(v) ^ detail::mask(sign)) + sign);
}
constexpr u64 from_uint64(u64 v) { return from_magnitude(0, v); }

// binary32 (bits) to double: exact.
constexpr u64 from_float(u32 f) {
  using namespace detail;
  const u64 sign = f >> 31;
  const u32 e = (f >> 23) & 0xFF;
  const u32 normal = static_cast<u32>(nonzero(e));
  const u32 significand = (f & 0x7FFFFF) | (normal << 23);
  const u64 finite = pack_exact(sign, static_cast<i32>(e + (normal ^ 1)) - 150, significand);
  const u64 special = (sign << 63) | kExponent | (static_cast<u64>(f & 0x7FFFFF) << 29) |
                      (kQuiet & mask(nonzero(f & 0x7FFFFF)));  // infinity, or the NaN quietened
  return select(mask(nonzero(e ^ 0xFF) ^ 1), special, finite);
}

// Double to binary32 (bits), rounded to nearest even.
constexpr u32 to_float(u64 d) {
  using namespace detail;
  const u64 sign = d >> 63;
  const Unpacked u = unpack(d);
  const u32 lz = clz64(u.significand);
  const u64 finite = round_pack<23, 8>(0, u.exponent - 885 - static_cast<i32>(lz), u.significand << (lz & 63)) &
                     mask(nonzero(u.significand));
  const u64 special = 0x7F800000 | ((d & kMantissa) >> 29) | (0x400000 & mask(is_nan(d)));
  return static_cast<u32>((sign << 31) | select(mask(is_special(d)), special, finite));
}

// Double to integer, truncated toward zero; out of range saturates and NaN gives 0.
namespace detail {
// |d| truncated, for |d| < 2^64 (larger magnitudes give garbage, which the callers replace).
constexpr u64 truncated_magnitude(u64 d) {
  const Unpacked u = unpack(d);
  const i32 up = u.exponent - 1075;  // shift left by up when >= 0, else right by -up
  const u64 left = u.significand << (static_cast<u32>(max0(up)) & 63);
  const u64 right = u.significand >> min63(static_cast<u32>(max0(-up)));
  return select(mask(negative(up) ^ 1), left, right);
}
// 1 if |d| >= 2^bits (NaN and infinity included).
constexpr u64 at_least_pow2(u64 d, int bits) { return less((static_cast<u64>(1022 + bits) << 52) | kMantissa, d & ~kSign); }
}  // namespace detail

constexpr std::int32_t to_int32(u64 d) {
  using namespace detail;
  const u64 sign = d >> 63;
  const u64 m = truncated_magnitude(d);
  const u64 value = (m ^ mask(sign)) + sign;
  const u64 saturated = 0x7FFFFFFFULL + sign;  // -2^31 is in range and equals the saturated value
  const u64 r = select(mask(is_nan(d)), 0, select(mask(at_least_pow2(d, 31)), saturated, value));
  return static_cast<std::int32_t>(static_cast<u32>(r));
}
constexpr u32 to_uint32(u64 d) {
  using namespace detail;
  const u64 m = truncated_magnitude(d);
  const u64 r = select(mask(at_least_pow2(d, 32)), 0xFFFFFFFFULL, m);
  return static_cast<u32>(r & mask((d >> 63 | is_nan(d)) ^ 1));
}
constexpr std::int64_t to_int64(u64 d) {
  using namespace detail;
  const u64 sign = d >> 63;
  const u64 m = truncated_magnitude(d);
  const u64 value = (m ^ mask(sign)) + sign;
  const u64 saturated = 0x7FFFFFFFFFFFFFFFULL + sign;
  return static_cast<std::int64_t>(select(mask(is_nan(d)), 0, select(mask(at_least_pow2(d, 63)), saturated, value)));
}
constexpr u64 to_uint64(u64 d) {
  using namespace detail;
  const u64 m = truncated_magnitude(d);
  const u64 r = select(mask(at_least_pow2(d, 64)), ~0ULL, m);
  return r & mask((d >> 63 | is_nan(d)) ^ 1);
}

// The comparison of a and b.
enum class Order : u32 { less = 0, equal = 1, greater = 2, unordered = 3 };
constexpr Order compare(u64 a, u64 b) {
  using namespace detail;
  const u64 unordered = is_nan(a) | is_nan(b);
  // -0 as +0, then a key whose unsigned order is the numeric order.
  a &= mask(nonzero(a & ~kSign));
  b &= mask(nonzero(b & ~kSign));
  const u64 ka = a ^ (mask(a >> 63) | kSign);
  const u64 kb = b ^ (mask(b >> 63) | kSign);
  const u64 lt = less(ka, kb);
  const u64 eq = nonzero(ka ^ kb) ^ 1;
  const u64 ordered = (2 - 2 * lt - eq);  // 0 less, 1 equal, 2 greater
  return static_cast<Order>(select(mask(unordered), 3, ordered));
}

}  // namespace lander::fw::soft_double
