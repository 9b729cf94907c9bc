// A check of the platform's double arithmetic: digests of +, -, *, / and sqrt over seeded operands,
// grouped so that a failing group says where the platform rounds differently. The controller's
// commands equal the learner's bit for bit only if every basic operation is IEEE 754 round to
// nearest even; on a core without a double-precision FPU (Cortex-M4F, M3, M33 without FPU) each
// operation is a call into the compiler's soft-float library, which this checks. The expected
// digests are computed on the host (tests/golden/arith.txt, `lander golden arith`).
#pragma once
#include <cstdint>
#include <cstring>

#include "lander/fw/fnv.hpp"
#include "lander/fw/math.hpp"
#include "lander/fw/rng.hpp"

namespace lander::fw::arith_check {

// Add and subtract: one group per exponent difference 0..kShifts-1 (alignment shifts are where
// soft-float additions keep or lose their rounding bits); then multiply, divide and square root;
// then multiply and divide with results near and below the smallest normal (gradual underflow),
// the conversions the controller uses (float to double and back, double to and from int64), and
// products and quotients built to sit on the rounding decision (ties, exact results and their
// neighbours), which random operands almost never reach. Last, the portable elementary functions
// (fw::math: sin, cos, exp, log, log10, normal_cdf), built from those operations: what the host's
// `--math portable` computes, so a target that matches these digests computes the same bits.
inline constexpr int kShifts = 64;
inline constexpr int kFixedGroups = 17;
inline constexpr int kGroups = 2 * kShifts + kFixedGroups;
inline constexpr int kCasesPerGroup = 256;

struct Digest : Fnv1a64 {
  void add(double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    if ((b & 0x7FF0000000000000ULL) == 0x7FF0000000000000ULL && (b & 0x000FFFFFFFFFFFFFULL) != 0) {
      b = 0x7FF8000000000000ULL;  // a NaN's sign and payload are not specified by IEEE 754
    }
    little_endian(b, 8);
  }
};

// A significand with a bias toward the patterns that exercise rounding: all zeros (a power of two),
// all ones, a single low bit, or random bits.
inline std::uint64_t significand(Rng& rng) {
  const std::uint64_t r = rng.next();
  switch (r & 3) {
    case 0: return (r >> 60) & 1 ? 0 : 0x000FFFFFFFFFFFFFULL;
    case 1: return (rng.next() >> 12) & (0x000FFFFFFFFFFFFFULL >> ((r >> 2) & 31));
    default: return rng.next() >> 12;
  }
}

inline double make(std::uint64_t sign, std::uint64_t biased_exponent, std::uint64_t mantissa) {
  const std::uint64_t bits = (sign << 63) | (biased_exponent << 52) | (mantissa & 0x000FFFFFFFFFFFFFULL);
  double d;
  std::memcpy(&d, &bits, sizeof d);
  return d;
}

inline int clamp_exponent(int e) { return e < 0 ? 0 : (e > 2046 ? 2046 : e); }

// The double sign * m * 2^scale for an integer 0 < m <= 2^53, built from its bits (a conversion
// would be one of the operations under test).
inline double from_integer(std::uint64_t sign, std::uint64_t m, int scale) {
  const int bits = 64 - __builtin_clzll(m);
  return make(sign, static_cast<std::uint64_t>(1023 + bits - 1 + scale), (m << (64 - bits)) >> 11);
}

// An odd integer in [lo, hi], for an odd hi.
inline std::uint64_t odd_in(Rng& rng, std::uint64_t lo, std::uint64_t hi) { return (lo + rng.next() % (hi - lo + 1)) | 1; }

// Calls op(a, b) in the place of every operation so that the platform, not the compiler's constant
// folder, computes it (the operands come from a generator at run time anyway).
struct Ops {
  double (*add)(double, double);
  double (*sub)(double, double);
  double (*mul)(double, double);
  double (*div)(double, double);
  double (*sqrt)(double);
  float (*to_float)(double);
  double (*from_float)(float);
  std::int64_t (*to_int64)(double);  // truncation toward zero, |x| < 2^63
  double (*from_int64)(std::int64_t);
};

// This platform's own operations, as the compiler emits them (hardware or soft-float calls).
inline constexpr Ops kPlatformOps{[](double a, double b) { return a + b; }, [](double a, double b) { return a - b; },
                                  [](double a, double b) { return a * b; }, [](double a, double b) { return a / b; },
                                  [](double a) { return __builtin_sqrt(a); },
                                  [](double a) { return static_cast<float>(a); },
                                  [](float a) { return static_cast<double>(a); },
                                  [](double a) { return static_cast<std::int64_t>(a); },
                                  [](std::int64_t a) { return static_cast<double>(a); }};

// The elementary function `which` (0 sin, 1 cos, 2 exp, 3 log, 4 log10, 5 normal_cdf) at an argument
// drawn from r (the range) and u (the value): sin and cos over |x| < 8, < 4e4 and up to their 3.3e9
// limit; exp over its whole range; log and log10 over every exponent, subnormals included; Phi over
// (-40, 40), past its saturation.
inline double elementary(int which, std::uint64_t r, std::uint64_t u) {
  const double unit = static_cast<double>(u >> 11) * 0x1p-53;  // [0, 1)
  const double centred = 2.0 * unit - 1.0;
  switch (which) {
    case 0:
    case 1: {
      const double range = (r & 3) == 0 ? math::kTrigLimit : (r & 3) == 1 ? 4e4 : 8.0;
      return which == 0 ? math::sin(centred * range) : math::cos(centred * range);
    }
    case 2: return math::exp(-745.5 + unit * 1456.0);
    case 3:
    case 4: {
      const double x = make(0, (r >> 3) % 2047, u >> 12);  // any positive finite double
      return which == 3 ? math::log(x) : math::log10(x);
    }
    default: return math::normal_cdf(40.0 * centred);
  }
}

// The group digests, in the order of group_name(): add with shift 0..63, subtract with shift 0..63,
// then the fixed groups.
inline void digests(const Ops& ops, std::uint64_t out[kGroups]) {
  Rng rng(0x5EEDA417ULL);
  for (int g = 0; g < kGroups; ++g) {
    Digest d;
    for (int i = 0; i < kCasesPerGroup; ++i) {
      const std::uint64_t r = rng.next();
      // Exponents from the subnormal range to near overflow; most cases in the middle.
      const std::uint64_t e = (r & 7) == 0 ? (r >> 3) % 2047 : 900 + (r >> 3) % 240;
      const double a = make((r >> 40) & 1, e == 0 ? 0 : e, significand(rng));
      if (g < 2 * kShifts) {
        const int shift = g % kShifts;
        const std::uint64_t eb = e > static_cast<std::uint64_t>(shift) ? e - static_cast<std::uint64_t>(shift) : 0;
        const double b = make((r >> 41) & 1, eb, significand(rng));
        d.add(g < kShifts ? ops.add(a, b) : ops.sub(a, b));
        d.add(g < kShifts ? ops.add(b, a) : ops.sub(b, a));
      } else if (g == 2 * kShifts) {
        d.add(ops.mul(a, make((r >> 41) & 1, 900 + (r >> 44) % 250, significand(rng))));
      } else if (g == 2 * kShifts + 1) {
        d.add(ops.div(a, make((r >> 41) & 1, 900 + (r >> 44) % 250, significand(rng))));
      } else if (g == 2 * kShifts + 2) {
        d.add(ops.sqrt(a < 0 ? -a : a));
      } else if (g == 2 * kShifts + 3) {  // product's exponent near 1 - 1023 and below
        const int ea = 1 + static_cast<int>((r >> 3) % 1000);
        const int eb = clamp_exponent(1023 - ea + 3 - static_cast<int>((r >> 44) % 60));
        const double x = make((r >> 40) & 1, static_cast<std::uint64_t>(ea), significand(rng));  // one draw a statement:
        const double y = make((r >> 41) & 1, static_cast<std::uint64_t>(eb), significand(rng));  // argument order is unspecified
        d.add(ops.mul(x, y));
      } else if (g == 2 * kShifts + 4) {  // quotient's exponent near 1 - 1023 and below
        const int ea = 1 + static_cast<int>((r >> 3) % 1000);
        const int eb = clamp_exponent(ea + 1023 - 3 + static_cast<int>((r >> 44) % 60));
        const double x = make((r >> 40) & 1, static_cast<std::uint64_t>(ea), significand(rng));
        const double y = make((r >> 41) & 1, static_cast<std::uint64_t>(eb), significand(rng));
        d.add(ops.div(x, y));
      } else if (g == 2 * kShifts + 5) {  // to float: exponents across float's normal and subnormal range
        d.add(static_cast<double>(ops.to_float(make((r >> 40) & 1, 1023 - 160 + (r >> 3) % 300, significand(rng)))));
      } else if (g == 2 * kShifts + 6) {
        std::uint32_t fb = static_cast<std::uint32_t>(rng.next() >> 32);
        if ((fb & 0x7F800000u) == 0x7F800000u) fb &= 0xBFFFFFFFu;  // no NaN or infinity
        float f;
        std::memcpy(&f, &fb, sizeof f);
        d.add(ops.from_float(f));
      } else if (g == 2 * kShifts + 7) {  // to int64: magnitudes 2^-2 .. 2^62
        d.add(static_cast<double>(ops.to_int64(make((r >> 40) & 1, 1021 + (r >> 3) % 64, significand(rng)))));
      } else if (g == 2 * kShifts + 8) {
        const std::uint64_t v = rng.next() >> ((r >> 3) % 64);
        d.add(ops.from_int64((r >> 40) & 1 ? -static_cast<std::int64_t>(v >> 1) : static_cast<std::int64_t>(v >> 1)));
      } else if (g == 2 * kShifts + 9) {
        // Products of an odd m < 2^53 and an odd k whose exact value has 54 or 55 significant bits:
        // the bits rounded off are 1 (an exact tie, which the bit above breaks to even), 01 or 11.
        const std::uint64_t k = 3 + 2 * ((r >> 3) % 2047);
        const std::uint64_t lo = ((1ULL << 53) + k - 1) / k;
        const std::uint64_t hi = ((1ULL << 55) - 1) / k;
        const std::uint64_t top = hi < (1ULL << 53) ? hi : (1ULL << 53) - 1;
        const std::uint64_t m = odd_in(rng, lo, (top - 1) | 1);  // the largest odd number <= top
        const int scale = static_cast<int>((r >> 20) % 200) - 100;
        const double x = from_integer((r >> 40) & 1, m, scale);
        const double y = from_integer((r >> 41) & 1, k, -scale / 2);
        d.add(ops.mul(x, y));
        d.add(ops.mul(y, x));
      } else if (g == 2 * kShifts + 10) {
        // Quotients that are exact (a = q b with q and b of at most 53 bits together) and those of
        // a's integer neighbours, whose remainders are the smallest possible.
        const int qbits = 1 + static_cast<int>((r >> 3) % 52);
        const std::uint64_t q = odd_in(rng, 1ULL << (qbits - 1), (1ULL << qbits) - 1);
        const int bbits = 1 + static_cast<int>((r >> 10) % static_cast<std::uint64_t>(53 - qbits));
        const std::uint64_t b = odd_in(rng, 1ULL << (bbits - 1), (1ULL << bbits) - 1);
        const std::uint64_t dividend = q * b;
        const int scale = static_cast<int>((r >> 20) % 200) - 100;
        const std::uint64_t sign = (r >> 40) & 1;
        const double y = from_integer((r >> 41) & 1, b, -scale / 2);
        d.add(ops.div(from_integer(sign, dividend, scale), y));
        d.add(ops.div(from_integer(sign, dividend + 1, scale), y));
        if (dividend > 1) d.add(ops.div(from_integer(sign, dividend - 1, scale), y));
      } else {
        d.add(elementary(g - (2 * kShifts + 11), r, rng.next()));
      }
    }
    out[g] = d.h;
  }
}

inline const char* group_name(int g, char buffer[16]) {
  const char* const fixed[kFixedGroups] = {"mul",      "div",        "sqrt",     "mul_tiny", "div_tiny",
                                           "to_float", "from_float", "to_int64", "from_int64", "mul_round",
                                           "div_exact", "sin",      "cos",      "exp",      "log",
                                           "log10",     "normal_cdf"};
  if (g >= 2 * kShifts) return fixed[g - 2 * kShifts];
  const int shift = g % kShifts;
  buffer[0] = g < kShifts ? 'a' : 's';
  buffer[1] = g < kShifts ? 'd' : 'u';
  buffer[2] = g < kShifts ? 'd' : 'b';
  buffer[3] = static_cast<char>('0' + shift / 10);
  buffer[4] = static_cast<char>('0' + shift % 10);
  buffer[5] = '\0';
  return buffer;
}

}  // namespace lander::fw::arith_check
