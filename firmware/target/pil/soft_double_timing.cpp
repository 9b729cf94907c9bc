// Instruction count of every soft-float helper lander_fw links in place of libgcc's
// (firmware/src/soft_double.cpp), over operands of every class: zeros, subnormals, normals of both
// signs, the largest, infinities, quiet and signalling NaNs, ties and cancellations, and seeded
// random bit patterns. The helpers must be straight-line: the test fails if any helper's count
// differs between two operands. Called by their __wrap_ names, so the M7 (whose double
// instructions leave it only the 64-bit integer conversions to call) checks the same code, and
// there also compares every result with the FPU's. Prints one JSON line, with libgcc's own dadd, dmul, ddiv and f2d over the same
// operands for comparison.
#include <bit>
#include <cstdint>

#include "lander/fw/rng.hpp"
#include "lander/fw/soft_double_abi.hpp"
#include "lander/target/runtime.hpp"
#include "lander/target/timing.hpp"
#include "timing_cases.hpp"

using u64 = std::uint64_t;
using u32 = std::uint32_t;

extern "C" {
// libgcc's own routines, for comparison (the --wrap options name them __real_).
u64 __real___aeabi_dadd(u64, u64);
u64 __real___aeabi_dmul(u64, u64);
u64 __real___aeabi_ddiv(u64, u64);
u64 __real___aeabi_f2d(u32);
}

namespace {

using namespace lander::target;
using lander::target::timing_cases::Range;
using lander::target::timing_cases::write_field;

struct Call {
  u64 a, b;
  u64 result;
};

// One probe a helper: exactly one call, its result stored.
#define LANDER_PROBE(name, expr)                          \
  __attribute__((noinline)) void name(void* context) {   \
    auto* c = static_cast<Call*>(context);               \
    const u64 a = c->a, b = c->b;                        \
    (void)b;                                              \
    c->result = static_cast<u64>(expr);                  \
  }
LANDER_PROBE(dadd, __wrap___aeabi_dadd(a, b))
LANDER_PROBE(dsub, __wrap___aeabi_dsub(a, b))
LANDER_PROBE(drsub, __wrap___aeabi_drsub(a, b))
LANDER_PROBE(dmul, __wrap___aeabi_dmul(a, b))
LANDER_PROBE(ddiv, __wrap___aeabi_ddiv(a, b))
LANDER_PROBE(i2d, __wrap___aeabi_i2d(static_cast<std::int32_t>(static_cast<u32>(a))))
LANDER_PROBE(ui2d, __wrap___aeabi_ui2d(static_cast<u32>(a)))
LANDER_PROBE(l2d, __wrap___aeabi_l2d(static_cast<std::int64_t>(a)))
LANDER_PROBE(ul2d, __wrap___aeabi_ul2d(a))
LANDER_PROBE(f2d, __wrap___aeabi_f2d(static_cast<u32>(a >> 32)))
LANDER_PROBE(d2f, __wrap___aeabi_d2f(a))
LANDER_PROBE(d2iz, __wrap___aeabi_d2iz(a))
LANDER_PROBE(d2uiz, __wrap___aeabi_d2uiz(a))
LANDER_PROBE(d2lz, __wrap___aeabi_d2lz(a))
LANDER_PROBE(d2ulz, __wrap___aeabi_d2ulz(a))
LANDER_PROBE(dcmpeq, __wrap___aeabi_dcmpeq(a, b))
LANDER_PROBE(dcmplt, __wrap___aeabi_dcmplt(a, b))
LANDER_PROBE(dcmple, __wrap___aeabi_dcmple(a, b))
LANDER_PROBE(dcmpge, __wrap___aeabi_dcmpge(a, b))
LANDER_PROBE(dcmpgt, __wrap___aeabi_dcmpgt(a, b))
LANDER_PROBE(dcmpun, __wrap___aeabi_dcmpun(a, b))
LANDER_PROBE(floor_, std::bit_cast<u64>(__wrap_floor(std::bit_cast<double>(a))))
LANDER_PROBE(sqrt_, std::bit_cast<u64>(__wrap_sqrt(std::bit_cast<double>(a))))
// libgcc's GNU comparisons answer by the sign of an int (stored sign-extended).
LANDER_PROBE(cmpdf2, static_cast<std::int64_t>(__wrap___cmpdf2(a, b)))
LANDER_PROBE(eqdf2, static_cast<std::int64_t>(__wrap___eqdf2(a, b)))
LANDER_PROBE(nedf2, static_cast<std::int64_t>(__wrap___nedf2(a, b)))
LANDER_PROBE(ltdf2, static_cast<std::int64_t>(__wrap___ltdf2(a, b)))
LANDER_PROBE(ledf2, static_cast<std::int64_t>(__wrap___ledf2(a, b)))
LANDER_PROBE(gtdf2, static_cast<std::int64_t>(__wrap___gtdf2(a, b)))
LANDER_PROBE(gedf2, static_cast<std::int64_t>(__wrap___gedf2(a, b)))
LANDER_PROBE(unorddf2, static_cast<std::int64_t>(__wrap___unorddf2(a, b)))

// The flag-setting comparisons return in the flags and keep r0-r3: called from assembly, the flags
// read back with the carry and zero conditions.
#define LANDER_FLAG_PROBE(name, helper)                                                         \
  __attribute__((noinline)) void name(void* context) {                                          \
    auto* c = static_cast<Call*>(context);                                                      \
    register u64 a asm("r0") = c->a;                                                            \
    register u64 b asm("r2") = c->b;                                                            \
    u32 flags;                                                                                  \
    asm volatile("bl " helper "\n\tmrs %[f], apsr" : [f] "=r"(flags), "+r"(a), "+r"(b) : : "ip", "lr", "cc", "memory"); \
    c->result = flags >> 29 & 3; /* Z and C */                                                  \
  }
LANDER_FLAG_PROBE(cdcmple, "__wrap___aeabi_cdcmple")
LANDER_FLAG_PROBE(cdcmpeq, "__wrap___aeabi_cdcmpeq")
LANDER_FLAG_PROBE(cdrcmple, "__wrap___aeabi_cdrcmple")
LANDER_PROBE(libgcc_dadd, __real___aeabi_dadd(a, b))
LANDER_PROBE(libgcc_dmul, __real___aeabi_dmul(a, b))
LANDER_PROBE(libgcc_ddiv, __real___aeabi_ddiv(a, b))
LANDER_PROBE(libgcc_f2d, __real___aeabi_f2d(static_cast<u32>(a >> 32)))
#undef LANDER_PROBE
#undef LANDER_FLAG_PROBE

// Where the core has double-precision instructions (the M7), the FPU's own answer for a helper on
// a pair of operands, to compare its result with: false where the FPU has no instruction for the
// operation (the 64-bit integer conversions are library calls there too) or C leaves it undefined.
// How results compare: as doubles (any NaN equals any NaN), as floats, as the Z flag alone
// (__aeabi_cdcmpeq promises no more), exactly, or (the GNU comparisons) by whether the returned
// int is 0, nonzero, < 0, <= 0, > 0 or >= 0 exactly when the reference predicate (0 or 1) holds.
enum class Same { as_double, as_float, zero_flag, exactly, zero, nonzero, negative, not_positive, positive, not_negative };
using Reference = bool (*)(u64 a, u64 b, u64& want);
double d(u64 x) { return std::bit_cast<double>(x); }
u64 bits(double x) { return std::bit_cast<u64>(x); }
bool fits(double x, double below, double above) { return x > below && x < above; }  // false for NaN
// Flags as the probes read them: bit 0 the carry (clear for less), bit 1 the zero flag (equal).
u64 flags(double x, double y) { return (x < y ? 0u : 1u) | (x == y ? 2u : 0u); }

struct Helper {
  const char* name;
  Probe probe;
  Reference reference = nullptr;
  Same same = Same::exactly;
};
#define LANDER_REF(expr) [](u64 a, u64 b, u64& want) { (void)a, (void)b; want = (expr); return true; }
#define LANDER_REF_IF(cond, expr) [](u64 a, u64 b, u64& want) { (void)b; if (!(cond)) return false; want = (expr); return true; }
constexpr Helper kHelpers[] = {
    {"dadd", dadd, LANDER_REF(bits(d(a) + d(b))), Same::as_double},
    {"dsub", dsub, LANDER_REF(bits(d(a) - d(b))), Same::as_double},
    {"drsub", drsub, LANDER_REF(bits(d(b) - d(a))), Same::as_double},
    {"dmul", dmul, LANDER_REF(bits(d(a) * d(b))), Same::as_double},
    {"ddiv", ddiv, LANDER_REF(bits(d(a) / d(b))), Same::as_double},
    {"i2d", i2d, LANDER_REF(bits(static_cast<double>(static_cast<std::int32_t>(static_cast<u32>(a)))))},
    {"ui2d", ui2d, LANDER_REF(bits(static_cast<double>(static_cast<u32>(a))))},
    {"l2d", l2d},
    {"ul2d", ul2d},
    {"f2d", f2d, LANDER_REF(bits(static_cast<double>(std::bit_cast<float>(static_cast<u32>(a >> 32))))), Same::as_double},
    {"d2f", d2f, LANDER_REF(std::bit_cast<u32>(static_cast<float>(d(a)))), Same::as_float},
    {"d2iz", d2iz, LANDER_REF_IF(fits(d(a), -0x1p31 - 1, 0x1p31), static_cast<u64>(static_cast<std::int32_t>(d(a))))},
    {"d2uiz", d2uiz, LANDER_REF_IF(fits(d(a), -1, 0x1p32), static_cast<u64>(static_cast<u32>(d(a))))},
    {"d2lz", d2lz},
    {"d2ulz", d2ulz},
    {"dcmpeq", dcmpeq, LANDER_REF(d(a) == d(b))},
    {"dcmplt", dcmplt, LANDER_REF(d(a) < d(b))},
    {"dcmple", dcmple, LANDER_REF(d(a) <= d(b))},
    {"dcmpge", dcmpge, LANDER_REF(d(a) >= d(b))},
    {"dcmpgt", dcmpgt, LANDER_REF(d(a) > d(b))},
    {"dcmpun", dcmpun, LANDER_REF(d(a) != d(a) || d(b) != d(b))},
    {"cdcmple", cdcmple, LANDER_REF(flags(d(a), d(b)))},
    {"cdcmpeq", cdcmpeq, LANDER_REF(flags(d(a), d(b))), Same::zero_flag},
    {"cdrcmple", cdrcmple, LANDER_REF(flags(d(b), d(a)))},
    {"floor", floor_, LANDER_REF(bits(__builtin_floor(d(a)))), Same::as_double},
    {"sqrt", sqrt_, LANDER_REF(bits(__builtin_sqrt(d(a)))), Same::as_double},
    {"cmpdf2", cmpdf2, LANDER_REF(d(a) < d(b)), Same::negative},  // ordered operands: like __ltdf2
    {"eqdf2", eqdf2, LANDER_REF(d(a) == d(b)), Same::zero},
    {"nedf2", nedf2, LANDER_REF(!(d(a) == d(b))), Same::nonzero},
    {"ltdf2", ltdf2, LANDER_REF(d(a) < d(b)), Same::negative},
    {"ledf2", ledf2, LANDER_REF(d(a) <= d(b)), Same::not_positive},
    {"gtdf2", gtdf2, LANDER_REF(d(a) > d(b)), Same::positive},
    {"gedf2", gedf2, LANDER_REF(d(a) >= d(b)), Same::not_negative},
    {"unorddf2", unorddf2, LANDER_REF(d(a) != d(a) || d(b) != d(b)), Same::nonzero},
};
#undef LANDER_REF
#undef LANDER_REF_IF
constexpr int kHelperCount = sizeof kHelpers / sizeof kHelpers[0];
constexpr Helper kLibgcc[] = {{"dadd", libgcc_dadd}, {"dmul", libgcc_dmul}, {"ddiv", libgcc_ddiv}, {"f2d", libgcc_f2d}};
#if defined(__ARM_FP) && (__ARM_FP & 8)
constexpr bool kFpuReference = true;
#else
constexpr bool kFpuReference = false;  // doubles are these helpers themselves: nothing to compare
#endif

bool same_result(Same how, u64 got, u64 want) {
  switch (how) {
    case Same::as_double: return got == want || (d(got) != d(got) && d(want) != d(want));
    case Same::as_float: {
      const float g = std::bit_cast<float>(static_cast<u32>(got)), w = std::bit_cast<float>(static_cast<u32>(want));
      return got == want || (g != g && w != w);
    }
    case Same::zero_flag: return ((got ^ want) & 2) == 0;
    case Same::exactly: return got == want;
    default: break;
  }
  const auto v = static_cast<std::int64_t>(got);
  const bool holds = how == Same::zero ? v == 0
                     : how == Same::nonzero ? v != 0
                     : how == Same::negative ? v < 0
                     : how == Same::not_positive ? v <= 0
                     : how == Same::positive ? v > 0
                                             : v >= 0;
  return holds == (want != 0);
}
constexpr int kLibgccCount = sizeof kLibgcc / sizeof kLibgcc[0];

// Operands of every class (as doubles; the float and integer probes take their bits).
constexpr u64 kSpecials[] = {
    0x0000000000000000, 0x8000000000000000,  // ±0
    0x0000000000000001, 0x800FFFFFFFFFFFFF,  // subnormals
    0x0010000000000000, 0x3FF0000000000000,  // smallest normal, 1
    0xBFF0000000000000, 0x3FEFFFFFFFFFFFFF,  // -1, just below 1
    0x3CA0000000000000, 0x41E0000000000000,  // 2^-53, 2^31
    0xC3E0000000000000, 0x43F0000000000000,  // -2^63, 2^64
    0x4330000000000001, 0x7FEFFFFFFFFFFFFF,  // 2^52 + 1, the largest
    0x7FF0000000000000, 0xFFF0000000000000,  // ±inf
    0x7FF8000000000000, 0x7FF0000000000001,  // quiet and signalling NaN
    0x3FF8000000000000, 0xC00C000000000000,  // 1.5, -3.5
    0x3DE6A293279E2F87, 0x433FFFFFFFFFFFFF,  // libgcc's exponent-33 cancellation, below 2^53
};
constexpr int kSpecialCount = sizeof kSpecials / sizeof kSpecials[0];
constexpr int kRandomPairs = 256;

// Writes ,"key":{"name":count, ...}, a count as [min, max] where it varied; returns how many varied.
int write_counts(const char* key, const Helper* helpers, const Range* ranges, int count) {
  write(",\"");
  write(key);
  write("\":{");
  int varying = 0;
  for (int h = 0; h < count; ++h) {
    write(h ? ",\"" : "\"");
    write(helpers[h].name);
    write("\":");
    if (ranges[h].min == ranges[h].max) {
      write_u64(ranges[h].min);
      continue;
    }
    ++varying;
    write("[");
    write_u64(ranges[h].min);
    write(",");
    write_u64(ranges[h].max);
    write("]");
  }
  write("}");
  return varying;
}

}  // namespace

int main() {
  timer_start();
  Range ranges[kHelperCount];
  Range libgcc[kLibgccCount];
  u64 checked = 0;
  int mismatches[kHelperCount] = {};
  lander::fw::Rng rng(0x50F7D0B1EULL);
  // Every pair of the special operands, then random pairs: exponents near each other or anywhere.
  for (int i = 0; i < kSpecialCount * kSpecialCount + kRandomPairs; ++i) {
    Call call{};
    if (i < kSpecialCount * kSpecialCount) {
      call.a = kSpecials[i / kSpecialCount];
      call.b = kSpecials[i % kSpecialCount];
    } else {
      call.a = rng.next();
      const u64 r = rng.next();
      call.b = i % 2 ? (call.a & 0xFFF0000000000000ULL) ^ ((r & 0x03F0000000000000ULL) >> (r & 3)) ^ (r >> 12) : r;
    }
    for (int h = 0; h < kHelperCount; ++h) {
      ranges[h].add(measure_instructions(kHelpers[h].probe, &call));
      u64 want = 0;
      if (!kFpuReference || kHelpers[h].reference == nullptr || !kHelpers[h].reference(call.a, call.b, want)) continue;
      ++checked;
      mismatches[h] += same_result(kHelpers[h].same, call.result, want) ? 0 : 1;
    }
    for (int h = 0; h < kLibgccCount; ++h) libgcc[h].add(measure_instructions(kLibgcc[h].probe, &call));
  }
  write("{\"image\":\"" LANDER_TARGET_IMAGE "\",\"cpu\":\"" LANDER_TARGET_CPU "\"");
  write_field("operand_pairs", ranges[0].count);
  const int varying = write_counts("helpers", kHelpers, ranges, kHelperCount);
  write_field("varying", static_cast<u64>(varying));
  write_counts("libgcc", kLibgcc, libgcc, kLibgccCount);  // the routines these replace
  // The results against the FPU's (M7; 0 checked where the core has no double instructions).
  write_field("checked_against_fpu", checked);
  write(",\"differing_from_fpu\":[");
  int differing = 0;
  for (int h = 0; h < kHelperCount; ++h) {
    if (mismatches[h] == 0) continue;
    write(differing++ ? ",\"" : "\"");
    write(kHelpers[h].name);
    write("\"");
  }
  write("]");
  write_field("calibration_instructions", calibration_instructions());
  write("}\n");
  const bool checked_enough = !kFpuReference || checked > 10000;
  return varying == 0 && differing == 0 && checked_enough && ranges[0].min > 0 ? kExitOk : kExitFailed;
}
