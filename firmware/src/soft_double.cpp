// The Arm run-time ABI's double-precision helpers, straight-line and correctly rounded
// (lander/fw/soft_double.hpp says what and why). Linked in place of libgcc's with --wrap=NAME for
// every NAME of firmware/CMakeLists.txt's LANDER_FW_SOFT_DOUBLE_HELPERS, the __aeabi_ names the
// compiler calls and libgcc's GNU names for the same routines, which only direct calls use. Cores
// with a double-precision FPU call only the conversions between double and 64-bit integers.
//
// Soft-float helpers pass doubles in core registers (r0:r1, r2:r3) whatever the float ABI, as
// 64-bit integers are passed: the wrappers take and return the bit patterns as integers, so no
// double, and no floating-point register, appears in them.
#include "lander/fw/soft_double.hpp"
#include "lander/fw/soft_double_abi.hpp"

#if defined(__arm__)
#include <bit>

namespace sd = lander::fw::soft_double;
using sd::u32;
using sd::u64;

#define LANDER_HELPER extern "C" [[gnu::used]]

LANDER_HELPER u64 __wrap___aeabi_dadd(u64 a, u64 b) noexcept { return sd::add(a, b); }
LANDER_HELPER u64 __wrap___aeabi_dsub(u64 a, u64 b) noexcept { return sd::sub(a, b); }
LANDER_HELPER u64 __wrap___aeabi_drsub(u64 a, u64 b) noexcept { return sd::sub(b, a); }
LANDER_HELPER u64 __wrap___aeabi_dmul(u64 a, u64 b) noexcept { return sd::mul(a, b); }
LANDER_HELPER u64 __wrap___aeabi_ddiv(u64 a, u64 b) noexcept { return sd::div(a, b); }
LANDER_HELPER u64 __wrap___aeabi_i2d(std::int32_t v) noexcept { return sd::from_int32(v); }
LANDER_HELPER u64 __wrap___aeabi_ui2d(u32 v) noexcept { return sd::from_uint32(v); }
LANDER_HELPER u64 __wrap___aeabi_l2d(std::int64_t v) noexcept { return sd::from_int64(v); }
LANDER_HELPER u64 __wrap___aeabi_ul2d(u64 v) noexcept { return sd::from_uint64(v); }
LANDER_HELPER u64 __wrap___aeabi_f2d(u32 f) noexcept { return sd::from_float(f); }
LANDER_HELPER u32 __wrap___aeabi_d2f(u64 d) noexcept { return sd::to_float(d); }
LANDER_HELPER std::int32_t __wrap___aeabi_d2iz(u64 d) noexcept { return sd::to_int32(d); }
LANDER_HELPER u32 __wrap___aeabi_d2uiz(u64 d) noexcept { return sd::to_uint32(d); }
LANDER_HELPER std::int64_t __wrap___aeabi_d2lz(u64 d) noexcept { return sd::to_int64(d); }
LANDER_HELPER u64 __wrap___aeabi_d2ulz(u64 d) noexcept { return sd::to_uint64(d); }

namespace {
constexpr u32 order(u64 a, u64 b) { return static_cast<u32>(sd::compare(a, b)); }
constexpr int is(u32 o, sd::Order want) { return static_cast<int>(sd::detail::nonzero(o ^ static_cast<u32>(want)) ^ 1); }
// -1, 0, 1 for less, equal, greater; unordered as `unordered_as`.
constexpr int ternary(u32 o, int unordered_as) {
  const int ordered = static_cast<int>(o) - 1;
  const int un = is(o, sd::Order::unordered);
  return ordered + (unordered_as - ordered) * un;
}
}  // namespace

LANDER_HELPER int __wrap___aeabi_dcmpeq(u64 a, u64 b) noexcept { return is(order(a, b), sd::Order::equal); }
LANDER_HELPER int __wrap___aeabi_dcmplt(u64 a, u64 b) noexcept { return is(order(a, b), sd::Order::less); }
LANDER_HELPER int __wrap___aeabi_dcmpgt(u64 a, u64 b) noexcept { return is(order(a, b), sd::Order::greater); }
LANDER_HELPER int __wrap___aeabi_dcmple(u64 a, u64 b) noexcept {
  const u32 o = order(a, b);
  return is(o, sd::Order::less) | is(o, sd::Order::equal);
}
LANDER_HELPER int __wrap___aeabi_dcmpge(u64 a, u64 b) noexcept {
  const u32 o = order(a, b);
  return is(o, sd::Order::greater) | is(o, sd::Order::equal);
}
LANDER_HELPER int __wrap___aeabi_dcmpun(u64 a, u64 b) noexcept { return is(order(a, b), sd::Order::unordered); }

// The flag-setting comparisons return in the flags: 0 less, 1 equal, 2 greater or unordered, which
// `cmp r0, #1` turns into C clear for less, Z set for equal, C set and Z clear otherwise.
LANDER_HELPER u32 lander_soft_double_flags(u64 a, u64 b) noexcept {
  const u32 o = order(a, b);
  return o - ((o >> 1) & o & 1);
}
// They preserve every core register but ip and lr (RTABI): the operands stay in r0-r3 for the
// caller. The helper above uses no floating-point register (integer code only, without calls:
// the target test target_soft_double_flags_integer_only checks the linked function).
asm(R"(
  .syntax unified
  .thumb
  .text
  .p2align 2
  .global __wrap___aeabi_cdcmple
  .global __wrap___aeabi_cdcmpeq
  .global __wrap___aeabi_cdrcmple
  .type __wrap___aeabi_cdcmple, %function
  .type __wrap___aeabi_cdcmpeq, %function
  .type __wrap___aeabi_cdrcmple, %function
  .thumb_func
__wrap___aeabi_cdcmple:
  .thumb_func
__wrap___aeabi_cdcmpeq:
  push {r0, r1, r2, r3, ip, lr}
  bl lander_soft_double_flags
  cmp r0, #1
  pop {r0, r1, r2, r3, ip, lr}
  bx lr
  .size __wrap___aeabi_cdcmple, . - __wrap___aeabi_cdcmple
  .thumb_func
__wrap___aeabi_cdrcmple:
  push {r0, r1, r2, r3, ip, lr}
  mov r0, r2
  mov r1, r3
  ldrd r2, r3, [sp]
  bl lander_soft_double_flags
  cmp r0, #1
  pop {r0, r1, r2, r3, ip, lr}
  bx lr
  .size __wrap___aeabi_cdrcmple, . - __wrap___aeabi_cdrcmple
)");

// libgcc's GNU names for the same routines: aliases, as in libgcc.
#define LANDER_ALIAS_OF(aeabi) __attribute__((alias("__wrap_" #aeabi)))
extern "C" u64 __wrap___adddf3(u64, u64) noexcept LANDER_ALIAS_OF(__aeabi_dadd);
extern "C" u64 __wrap___subdf3(u64, u64) noexcept LANDER_ALIAS_OF(__aeabi_dsub);
extern "C" u64 __wrap___muldf3(u64, u64) noexcept LANDER_ALIAS_OF(__aeabi_dmul);
extern "C" u64 __wrap___divdf3(u64, u64) noexcept LANDER_ALIAS_OF(__aeabi_ddiv);
extern "C" u64 __wrap___floatsidf(std::int32_t) noexcept LANDER_ALIAS_OF(__aeabi_i2d);
extern "C" u64 __wrap___floatunsidf(u32) noexcept LANDER_ALIAS_OF(__aeabi_ui2d);
extern "C" u64 __wrap___floatdidf(std::int64_t) noexcept LANDER_ALIAS_OF(__aeabi_l2d);
extern "C" u64 __wrap___floatundidf(u64) noexcept LANDER_ALIAS_OF(__aeabi_ul2d);
extern "C" u64 __wrap___extendsfdf2(u32) noexcept LANDER_ALIAS_OF(__aeabi_f2d);
extern "C" u32 __wrap___truncdfsf2(u64) noexcept LANDER_ALIAS_OF(__aeabi_d2f);
extern "C" std::int32_t __wrap___fixdfsi(u64) noexcept LANDER_ALIAS_OF(__aeabi_d2iz);
extern "C" u32 __wrap___fixunsdfsi(u64) noexcept LANDER_ALIAS_OF(__aeabi_d2uiz);
extern "C" std::int64_t __wrap___fixdfdi(u64) noexcept LANDER_ALIAS_OF(__aeabi_d2lz);
extern "C" u64 __wrap___fixunsdfdi(u64) noexcept LANDER_ALIAS_OF(__aeabi_d2ulz);
#undef LANDER_ALIAS_OF
// Their comparisons return a number whose sign answers the question; unordered answers false:
// __eqdf2 and __nedf2 give nonzero, __ltdf2 and __ledf2 positive, __gtdf2 and __gedf2 negative.
LANDER_HELPER int __wrap___cmpdf2(u64 a, u64 b) noexcept { return ternary(order(a, b), 1); }
LANDER_HELPER int __wrap___eqdf2(u64 a, u64 b) noexcept { return ternary(order(a, b), 1); }
LANDER_HELPER int __wrap___nedf2(u64 a, u64 b) noexcept { return ternary(order(a, b), 1); }
LANDER_HELPER int __wrap___ltdf2(u64 a, u64 b) noexcept { return ternary(order(a, b), 1); }
LANDER_HELPER int __wrap___ledf2(u64 a, u64 b) noexcept { return ternary(order(a, b), 1); }
LANDER_HELPER int __wrap___gtdf2(u64 a, u64 b) noexcept { return ternary(order(a, b), -1); }
LANDER_HELPER int __wrap___gedf2(u64 a, u64 b) noexcept { return ternary(order(a, b), -1); }
LANDER_HELPER int __wrap___unorddf2(u64 a, u64 b) noexcept { return is(order(a, b), sd::Order::unordered); }

// The C library's floor and sqrt, which the controller calls on cores without double-precision
// instructions for them (newlib's take paths that depend on the argument). These follow the
// platform's own float ABI: the argument and result may be in a floating-point register.
LANDER_HELPER double __wrap_floor(double x) noexcept { return std::bit_cast<double>(sd::floor(std::bit_cast<u64>(x))); }
LANDER_HELPER double __wrap_sqrt(double x) noexcept { return std::bit_cast<double>(sd::sqrt(std::bit_cast<u64>(x))); }
#endif
