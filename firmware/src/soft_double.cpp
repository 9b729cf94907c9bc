// Arm EABI soft-float double addition, corrected (lander/fw/soft_double.hpp says what and why).
// Linked in place of libgcc's entry points with --wrap=__aeabi_dadd,__aeabi_dsub,__aeabi_drsub and
// their GNU aliases __adddf3,__subdf3 (lander_fw adds the options on Arm); __real_* are libgcc's
// own. Compiled code calls only the __aeabi_ names, and cores with a double-precision FPU none.
#include "lander/fw/soft_double.hpp"

#if defined(__arm__)
#include <cstring>

namespace {

using lander::fw::soft_double::exact_opposite_sum_shift33;
using lander::fw::soft_double::kSign;
using lander::fw::soft_double::opposite_shift33;

std::uint64_t bits_of(double d) {
  std::uint64_t u;
  std::memcpy(&u, &d, sizeof u);
  return u;
}
std::uint32_t high_word(double d) { return static_cast<std::uint32_t>(bits_of(d) >> 32); }

// The rare case, out of line. b_sign_flip turns a - b into a + (-b). Falls back to libgcc for NaN
// and infinity, which pass the high-word test.
[[gnu::noinline, gnu::cold]] double exact_or(double a, double b, std::uint64_t b_sign_flip, double libgcc_result_if_not(double, double)) {
  std::uint64_t sum;
  if (!exact_opposite_sum_shift33(bits_of(a), bits_of(b) ^ b_sign_flip, sum)) return libgcc_result_if_not(a, b);
  double d;
  std::memcpy(&d, &sum, sizeof d);
  return d;
}

}  // namespace

// The run-time ABI's helpers take and return doubles in core registers, whatever the float ABI.
#define LANDER_AEABI extern "C" __attribute__((pcs("aapcs")))
LANDER_AEABI double __real___aeabi_dadd(double, double);
LANDER_AEABI double __real___aeabi_dsub(double, double);

namespace {
double libgcc_add(double a, double b) { return __real___aeabi_dadd(a, b); }
double libgcc_sub(double a, double b) { return __real___aeabi_dsub(a, b); }
}  // namespace

LANDER_AEABI double __wrap___aeabi_dadd(double a, double b) {
  if (opposite_shift33(high_word(a), high_word(b))) return exact_or(a, b, 0, libgcc_add);
  return __real___aeabi_dadd(a, b);
}
LANDER_AEABI double __wrap___aeabi_dsub(double a, double b) {  // a - b
  if (opposite_shift33(high_word(a), high_word(b) ^ 0x80000000u)) return exact_or(a, b, kSign, libgcc_sub);
  return __real___aeabi_dsub(a, b);
}
LANDER_AEABI double __wrap___aeabi_drsub(double a, double b) {  // b - a
  return __wrap___aeabi_dsub(b, a);
}
// libgcc defines __adddf3 and __subdf3 at the same addresses as __aeabi_dadd and __aeabi_dsub.
LANDER_AEABI double __wrap___adddf3(double a, double b) { return __wrap___aeabi_dadd(a, b); }
LANDER_AEABI double __wrap___subdf3(double a, double b) { return __wrap___aeabi_dsub(a, b); }
#endif
