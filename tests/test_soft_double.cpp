// lander/fw/soft_double.hpp, the integer double arithmetic that Cortex-M cores without a
// double-precision FPU run in place of libgcc's, against this machine's IEEE 754 hardware, bit for
// bit. NaN results must be quiet NaNs; their sign and payload are not compared.
#include <algorithm>
#include <bit>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <limits>

#include "lander/fw/rng.hpp"
#include "lander/fw/soft_double.hpp"

namespace sd = lander::fw::soft_double;
using u64 = std::uint64_t;
using u32 = std::uint32_t;

namespace {

u64 bits(double d) { return std::bit_cast<u64>(d); }
double value(u64 b) { return std::bit_cast<double>(b); }

bool is_nan(u64 b) { return (b & ~sd::kSign) > sd::kExponent; }
bool same(u64 got, u64 want) {
  if (is_nan(want)) return is_nan(got) && (got & sd::kQuiet) != 0;
  return got == want;
}

// Operands biased toward where soft-float arithmetic goes wrong: special values, subnormals, the
// extremes of the exponent range, significands of all zeros, all ones or a single low bit, and
// exponents close to the other operand's.
class Operands {
 public:
  explicit Operands(u64 seed) : rng_(seed) {}
  u64 significand() {
    const u64 r = rng_.next();
    switch (r & 7) {
      case 0: return 0;
      case 1: return sd::kMantissa;
      case 2: return 1;
      case 3: return (rng_.next() >> 12) & (sd::kMantissa >> ((r >> 3) & 63));
      case 4: return (rng_.next() >> 12) | 1;
      default: return rng_.next() >> 12;
    }
  }
  u64 exponent() {
    const u64 r = rng_.next();
    switch (r & 7) {
      case 0: return (r >> 3) % 2048;               // anywhere, NaN and infinity included
      case 1: return (r >> 3) % 4;                  // zero, subnormal and the smallest normals
      case 2: return 2047 - (r >> 3) % 4;           // the largest, infinity and NaN
      default: return 1023 - 70 + (r >> 3) % 140;  // ordinary magnitudes
    }
  }
  u64 any() { return ((rng_.next() & 1) << 63) | (exponent() << 52) | significand(); }
  // A second operand whose exponent is within 64 of `a`'s (where additions align and cancel).
  u64 near(u64 a) {
    const u64 r = rng_.next();
    const long e = static_cast<long>((a >> 52) & 0x7FF) + static_cast<long>(r % 131) - 65;
    const u64 eb = e < 0 ? 0 : (e > 2047 ? 2047 : static_cast<u64>(e));
    return (((r >> 10) & 1) << 63) | (eb << 52) | significand();
  }
  u64 next() { return rng_.next(); }

 private:
  lander::fw::Rng rng_;
};

constexpr int kCases = 1000000;

}  // namespace

TEST_CASE("soft-double add, sub, mul and div equal the hardware's, bit for bit") {
  Operands ops(1);
  int failures = 0;
  for (int i = 0; i < kCases && failures < 10; ++i) {
    const u64 a = ops.any();
    const u64 b = i % 2 ? ops.near(a) : ops.any();
    const double x = value(a), y = value(b);
    const struct {
      const char* op;
      u64 got, want;
    } results[] = {{"+", sd::add(a, b), bits(x + y)},
                   {"-", sd::sub(a, b), bits(x - y)},
                   {"*", sd::mul(a, b), bits(x * y)},
                   {"/", sd::div(a, b), bits(x / y)}};
    for (const auto& r : results) {
      if (same(r.got, r.want)) continue;
      ++failures;
      FAIL_CHECK(std::hexfloat << x << ' ' << r.op << ' ' << y << ": " << std::hex << r.got << ", hardware " << r.want);
    }
  }
  CHECK(failures == 0);
}

// libgcc's addition truncates some opposite-sign sums whose exponents differ by exactly 33 and whose
// difference loses its leading bit; this is the case target_arith's add33 and sub33 groups caught.
TEST_CASE("soft-double add rounds the exponent-33 cancellations libgcc truncates") {
  lander::fw::Rng rng(33);
  const auto mantissa = [&rng] {
    const u64 r = rng.next();
    if ((r & 3) == 0) return (r >> 8) & 1 ? u64{0} : sd::kMantissa;  // at a power of two, or just below
    if ((r & 3) == 1) {  // exact ties: the 32 or 33 bits rounded off are 100...0
      const int k = 32 + static_cast<int>((r >> 9) & 1);
      return ((rng.next() >> 12) & ~((u64{1} << k) - 1)) | (u64{1} << (k - 1));
    }
    return rng.next() >> 12;
  };
  int failures = 0, subnormal = 0;
  for (int i = 0; i < kCases && failures < 10; ++i) {
    const u64 r = rng.next();
    const u64 ea = 34 + (r % 2013);                                  // 34 ... 2046
    const u64 eb = ea == 34 && (r >> 20) % 4 == 0 ? 0 : ea - 33;     // a subnormal smaller operand too
    const u64 sign = (r >> 40) & 1;
    const u64 a = (sign << 63) | (ea << 52) | mantissa();
    const u64 b = ((1 - sign) << 63) | (eb << 52) | mantissa();
    const u64 sum = sd::add(a, b), want = bits(value(a) + value(b));
    if (sum != want) {
      ++failures;
      FAIL_CHECK(std::hex << a << " + " << b << ": " << sum << ", hardware " << want);
    }
    subnormal += eb == 0;
  }
  CHECK(failures == 0);
  CHECK(subnormal > 100);
  CHECK(sd::add(bits(1.0), bits(-0x1.6a293279e2f87p-33)) == bits(1.0 - 0x1.6a293279e2f87p-33));
}

TEST_CASE("soft-double products and quotients on the rounding decision are rounded to nearest even") {
  // Products of an odd m < 2^53 and a small odd k that need 54 or 55 bits: the bits rounded off are
  // 1 (a tie), 01 or 11; quotients that are exact and those of the dividend's neighbours.
  lander::fw::Rng rng(7);
  int failures = 0, ties = 0;
  for (int i = 0; i < kCases / 4 && failures < 10; ++i) {
    const u64 r = rng.next();
    const u64 k = 3 + 2 * ((r >> 3) % 2047);
    const u64 m = (((1ULL << 53) + k - 1) / k + rng.next() % ((1ULL << 53) / k)) | 1;
    const double x = std::ldexp(static_cast<double>(m), static_cast<int>((r >> 20) % 2000) - 1000 - 52);
    const double y = static_cast<double>(k);
    const double p = x * y;
    const double error = std::fma(x, y, -p);
    ties += error != 0 && std::fabs(p) >= 0x1p-1022 && std::fabs(error) == std::ldexp(1.0, std::ilogb(p) - 53);
    if (!same(sd::mul(bits(x), bits(y)), bits(p))) {
      ++failures;
      FAIL_CHECK(std::hexfloat << x << " * " << y);
    }
    const double q = p / y;
    if (!same(sd::div(bits(p), bits(y)), bits(q))) {
      ++failures;
      FAIL_CHECK(std::hexfloat << p << " / " << y);
    }
    const double pn = std::nextafter(p, 0.0);
    if (!same(sd::div(bits(pn), bits(y)), bits(pn / y))) {
      ++failures;
      FAIL_CHECK(std::hexfloat << pn << " / " << y);
    }
  }
  CHECK(failures == 0);
  CHECK(ties > 1000);
}

TEST_CASE("soft-double special operands follow IEEE 754") {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double tiny = std::numeric_limits<double>::denorm_min();
  const double big = std::numeric_limits<double>::max();
  const u64 snan = 0x7FF0000000000001ULL;  // signalling: results must come out quiet
  const double specials[] = {0.0, -0.0, 1.0, -1.0, inf, -inf, nan, -nan, value(snan), tiny, -tiny, big, -big,
                             std::numeric_limits<double>::min(), 0x1.fffffffffffffp-1023, 0.5, 3.0, -7.25};
  for (const double x : specials) {
    for (const double y : specials) {
      CAPTURE(x, y);
      CHECK(same(sd::add(bits(x), bits(y)), bits(x + y)));
      CHECK(same(sd::sub(bits(x), bits(y)), bits(x - y)));
      CHECK(same(sd::mul(bits(x), bits(y)), bits(x * y)));
      CHECK(same(sd::div(bits(x), bits(y)), bits(x / y)));
      const sd::Order o = sd::compare(bits(x), bits(y));
      CHECK((o == sd::Order::unordered) == (std::isnan(x) || std::isnan(y)));
      CHECK((o == sd::Order::less) == (x < y));
      CHECK((o == sd::Order::equal) == (x == y));
      CHECK((o == sd::Order::greater) == (x > y));
    }
  }
  CHECK(sd::add(bits(big), bits(big)) == bits(inf));                // overflow rounds to infinity
  CHECK(sd::add(bits(-0.0), bits(-0.0)) == bits(-0.0));
  CHECK(sd::sub(bits(1.0), bits(1.0)) == bits(0.0));               // exact cancellation is +0
  CHECK(sd::mul(bits(tiny), bits(0.5)) == bits(0.0));              // a tie to even: 0
  CHECK(sd::mul(bits(3 * tiny), bits(0.5)) == bits(2 * tiny));     // 1.5 ulp: a tie to even, 2
}

TEST_CASE("soft-double division's reciprocal and quotient estimates stay within their bounds") {
  // The reciprocal of b in [2^31, 2^32) within 2^-29 relative of 2^63 / b and never above it, at the
  // ends of the range and between; the quotient digits then need one of their two correction steps.
  lander::fw::Rng rng(17);
  double worst = 0;
  int above = 0;
  for (int i = 0; i < kCases; ++i) {
    const u32 b = i < 4 ? (i < 2 ? 0x80000000u + static_cast<u32>(i) : 0xFFFFFFFFu - static_cast<u32>(i - 2))
                        : static_cast<u32>(rng.next() >> 32) | 0x80000000u;
    const long double exact = std::ldexp(1.0L, 63) / b;
    const long double x = static_cast<long double>(sd::detail::reciprocal(b));
    above += x > exact;
    worst = std::max(worst, static_cast<double>(std::fabs(x - exact) / exact));
  }
  CHECK(worst < 0x1p-29);
  CHECK(above == 0);
  Operands ops(19);
  int failures = 0;
  for (int i = 0; i < kCases && failures < 10; ++i) {
    const u64 ma = ops.significand() | (1ULL << 52);
    const u64 mb = i % 5 == 0 ? (1ULL << 52) + (ops.next() & 0xFF) : (ops.significand() | (1ULL << 52));
    const auto two = sd::detail::divide_significands<2>(ma, mb);
    const auto one = sd::detail::divide_significands<1>(ma, mb);
    if (two.quotient != one.quotient || two.remainder != one.remainder) {
      ++failures;
      FAIL_CHECK(std::hex << ma << " / " << mb << " needs a second correction");
    }
  }
  CHECK(failures == 0);
}

TEST_CASE("soft-double sqrt and floor equal the hardware's") {
  Operands ops(13);
  int failures = 0;
  for (int i = 0; i < kCases && failures < 10; ++i) {
    const u64 a = i % 2 ? ops.any() & ~sd::kSign : ops.any();
    const double x = value(a);
    if (!same(sd::sqrt(a), bits(std::sqrt(x)))) {
      ++failures;
      FAIL_CHECK("sqrt " << std::hexfloat << x << ": " << std::hex << sd::sqrt(a));
    }
    // floor around the integers: small magnitudes, halves, and exponents near 52.
    const u64 b = i % 3 == 0 ? a : bits(std::ldexp(static_cast<double>(static_cast<std::int64_t>(ops.next() >> 8)), -static_cast<int>(ops.next() % 60)) * (i % 2 ? -1 : 1));
    if (!same(sd::floor(b), bits(std::floor(value(b))))) {
      ++failures;
      FAIL_CHECK("floor " << std::hexfloat << value(b) << ": " << std::hex << sd::floor(b));
    }
  }
  CHECK(failures == 0);
  const double inf = std::numeric_limits<double>::infinity();
  for (const double x : {0.0, -0.0, inf, -inf, -1.0, -0.5, 0.5, -0x1p-1074, 0x1p-1074, 0x1p52, -0x1p52 - 2, 4503599627370495.5, -4503599627370495.5}) {
    CAPTURE(x);
    CHECK(same(sd::sqrt(bits(x)), bits(std::sqrt(x))));
    CHECK(same(sd::floor(bits(x)), bits(std::floor(x))));
  }
}

TEST_CASE("soft-double comparisons order every pair as the hardware does") {
  Operands ops(5);
  int failures = 0;
  for (int i = 0; i < kCases && failures < 10; ++i) {
    const u64 a = ops.any();
    const u64 b = i % 4 == 0 ? a ^ (ops.next() & 1) : (i % 4 == 1 ? a ^ sd::kSign : ops.near(a));
    const double x = value(a), y = value(b);
    const sd::Order want = std::isnan(x) || std::isnan(y) ? sd::Order::unordered
                           : x < y                        ? sd::Order::less
                           : x == y                       ? sd::Order::equal
                                                          : sd::Order::greater;
    if (sd::compare(a, b) != want) {
      ++failures;
      FAIL_CHECK(std::hexfloat << x << " <=> " << y);
    }
  }
  CHECK(failures == 0);
}

TEST_CASE("soft-double conversions equal the hardware's") {
  Operands ops(9);
  lander::fw::Rng rng(11);
  int failures = 0;
  for (int i = 0; i < kCases && failures < 10; ++i) {
    const u64 r = rng.next();
    // Integers of every width, to double.
    const u64 v = r >> (rng.next() % 64);
    const auto i32 = static_cast<std::int32_t>(static_cast<u32>(v));
    const auto i64 = static_cast<std::int64_t>(v);
    if (sd::from_int32(i32) != bits(static_cast<double>(i32))) {
      ++failures;
      FAIL_CHECK("int32 " << i32);
    }
    if (sd::from_uint32(static_cast<u32>(v)) != bits(static_cast<double>(static_cast<u32>(v)))) {
      ++failures;
      FAIL_CHECK("uint32 " << v);
    }
    if (sd::from_int64(i64) != bits(static_cast<double>(i64))) {
      ++failures;
      FAIL_CHECK("int64 " << i64);
    }
    if (sd::from_uint64(v) != bits(static_cast<double>(v))) {
      ++failures;
      FAIL_CHECK("uint64 " << v);
    }
    // binary32 to double and back: every float class, and doubles across float's whole range.
    const u32 fb = static_cast<u32>(rng.next() >> 32);
    const float f = std::bit_cast<float>(fb);
    if (!same(sd::from_float(fb), bits(static_cast<double>(f)))) {
      ++failures;
      FAIL_CHECK("float " << std::hex << fb);
    }
    const u64 d = (i % 2) ? ops.any() : ((r & sd::kSign) | ((1023 - 160 + (r >> 3) % 300) << 52) | ops.significand());
    const float df = static_cast<float>(value(d));
    const u32 got = sd::to_float(d), want = std::bit_cast<u32>(df);
    if (std::isnan(df) ? !(std::isnan(std::bit_cast<float>(got)) && (got & 0x400000)) : got != want) {
      {
      ++failures;
      FAIL_CHECK("to float " << std::hexfloat << value(d));
    }
    }
    // Double to integers, truncated, where the result is defined.
    const double t = value(d);
    if (std::fabs(t) < 0x1p31) {
      if (sd::to_int32(d) != static_cast<std::int32_t>(t)) {
      ++failures;
      FAIL_CHECK("to int32 " << std::hexfloat << t);
    }
    }
    if (t > -1 && t < 0x1p32) {
      if (sd::to_uint32(d) != static_cast<u32>(t)) {
      ++failures;
      FAIL_CHECK("to uint32 " << std::hexfloat << t);
    }
    }
    if (std::fabs(t) < 0x1p63) {
      if (sd::to_int64(d) != static_cast<std::int64_t>(t)) {
      ++failures;
      FAIL_CHECK("to int64 " << std::hexfloat << t);
    }
    }
    if (t > -1 && t < 0x1p64) {
      if (sd::to_uint64(d) != static_cast<u64>(t)) {
      ++failures;
      FAIL_CHECK("to uint64 " << std::hexfloat << t);
    }
    }
  }
  CHECK(failures == 0);
  // Out of range, as libgcc: saturated, NaN 0, negative to unsigned 0.
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  CHECK(sd::to_int32(bits(0x1p40)) == std::numeric_limits<std::int32_t>::max());
  CHECK(sd::to_int32(bits(-inf)) == std::numeric_limits<std::int32_t>::min());
  CHECK(sd::to_int32(bits(-0x1p31)) == std::numeric_limits<std::int32_t>::min());
  CHECK(sd::to_int32(bits(nan)) == 0);
  CHECK(sd::to_uint32(bits(-5.0)) == 0);
  CHECK(sd::to_uint32(bits(inf)) == 0xFFFFFFFFu);
  CHECK(sd::to_int64(bits(-0x1p70)) == std::numeric_limits<std::int64_t>::min());
  CHECK(sd::to_int64(bits(nan)) == 0);
  CHECK(sd::to_uint64(bits(0x1p64)) == ~u64{0});
  CHECK(sd::to_uint64(bits(-1.5)) == 0);
  CHECK(sd::from_int32(std::numeric_limits<std::int32_t>::min()) == bits(-0x1p31));
  CHECK(sd::from_int64(std::numeric_limits<std::int64_t>::min()) == bits(-0x1p63));
  CHECK(sd::from_uint64(~u64{0}) == bits(0x1p64));
  CHECK(sd::from_int32(0) == bits(0.0));
}
