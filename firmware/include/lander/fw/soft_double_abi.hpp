// The Arm run-time ABI's double-precision helpers as lander_fw defines them (firmware/src/
// soft_double.cpp) under the --wrap names of LANDER_FW_SOFT_DOUBLE_HELPERS: doubles travel as their
// bit patterns in core registers, as the ABI passes them whatever the float ABI. One declaration
// for the definitions and for what calls them by these names (target_soft_double_timing).
// __wrap___aeabi_cdcmple, cdcmpeq and cdrcmple return in the flags and are not C functions.
#pragma once
#include <cstdint>

#if defined(__arm__)
extern "C" {
std::uint64_t __wrap___aeabi_dadd(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___aeabi_dsub(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___aeabi_drsub(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___aeabi_dmul(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___aeabi_ddiv(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___aeabi_i2d(std::int32_t) noexcept;
std::uint64_t __wrap___aeabi_ui2d(std::uint32_t) noexcept;
std::uint64_t __wrap___aeabi_l2d(std::int64_t) noexcept;
std::uint64_t __wrap___aeabi_ul2d(std::uint64_t) noexcept;
std::uint64_t __wrap___aeabi_f2d(std::uint32_t) noexcept;
std::uint32_t __wrap___aeabi_d2f(std::uint64_t) noexcept;
std::int32_t __wrap___aeabi_d2iz(std::uint64_t) noexcept;
std::uint32_t __wrap___aeabi_d2uiz(std::uint64_t) noexcept;
std::int64_t __wrap___aeabi_d2lz(std::uint64_t) noexcept;
std::uint64_t __wrap___aeabi_d2ulz(std::uint64_t) noexcept;
int __wrap___aeabi_dcmpeq(std::uint64_t, std::uint64_t) noexcept;
int __wrap___aeabi_dcmplt(std::uint64_t, std::uint64_t) noexcept;
int __wrap___aeabi_dcmple(std::uint64_t, std::uint64_t) noexcept;
int __wrap___aeabi_dcmpge(std::uint64_t, std::uint64_t) noexcept;
int __wrap___aeabi_dcmpgt(std::uint64_t, std::uint64_t) noexcept;
int __wrap___aeabi_dcmpun(std::uint64_t, std::uint64_t) noexcept;
// libgcc's GNU names (the first fourteen are aliases of the __aeabi_ ones above).
std::uint64_t __wrap___adddf3(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___subdf3(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___muldf3(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___divdf3(std::uint64_t, std::uint64_t) noexcept;
std::uint64_t __wrap___floatsidf(std::int32_t) noexcept;
std::uint64_t __wrap___floatunsidf(std::uint32_t) noexcept;
std::uint64_t __wrap___floatdidf(std::int64_t) noexcept;
std::uint64_t __wrap___floatundidf(std::uint64_t) noexcept;
std::uint64_t __wrap___extendsfdf2(std::uint32_t) noexcept;
std::uint32_t __wrap___truncdfsf2(std::uint64_t) noexcept;
std::int32_t __wrap___fixdfsi(std::uint64_t) noexcept;
std::uint32_t __wrap___fixunsdfsi(std::uint64_t) noexcept;
std::int64_t __wrap___fixdfdi(std::uint64_t) noexcept;
std::uint64_t __wrap___fixunsdfdi(std::uint64_t) noexcept;
int __wrap___cmpdf2(std::uint64_t, std::uint64_t) noexcept;
int __wrap___eqdf2(std::uint64_t, std::uint64_t) noexcept;
int __wrap___nedf2(std::uint64_t, std::uint64_t) noexcept;
int __wrap___ltdf2(std::uint64_t, std::uint64_t) noexcept;
int __wrap___ledf2(std::uint64_t, std::uint64_t) noexcept;
int __wrap___gtdf2(std::uint64_t, std::uint64_t) noexcept;
int __wrap___gedf2(std::uint64_t, std::uint64_t) noexcept;
int __wrap___unorddf2(std::uint64_t, std::uint64_t) noexcept;
// The C library's, in the platform's own float ABI.
double __wrap_floor(double) noexcept;
double __wrap_sqrt(double) noexcept;
}
#endif
