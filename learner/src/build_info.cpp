#include "lander/learn/build_info.hpp"

#include <bit>
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstdio>
#if defined(__GLIBC__)
#include <gnu/libc-version.h>
#endif

#include "lander/sim/host_math.hpp"

#define LANDER_STRINGIFY2(x) #x
#define LANDER_STRINGIFY(x) LANDER_STRINGIFY2(x)

namespace lander::learn {

const char* build_compiler() {
#if defined(__clang__)
  return "Clang " LANDER_STRINGIFY(__clang_major__) "." LANDER_STRINGIFY(__clang_minor__) "." LANDER_STRINGIFY(
      __clang_patchlevel__);
#elif defined(__GNUC__)
  return "GCC " LANDER_STRINGIFY(__GNUC__) "." LANDER_STRINGIFY(__GNUC_MINOR__) "." LANDER_STRINGIFY(
      __GNUC_PATCHLEVEL__);
#else
  return "an unknown compiler";
#endif
}

namespace {

std::string compute_math_library(sim::MathLibrary library) {
  const bool portable = library == sim::MathLibrary::portable;
  // The inputs cover the ranges the simulator and the learner use. glibc's FMA and SSE2 variants
  // disagree on about 1 in 1,400 exp results and 1 in 2,000 erfc results there, so 8,192 inputs
  // each tell them apart all but surely. volatile: the calls must happen here, at run time, not be
  // folded by the compiler with its own math.
  std::uint64_t state = 0x9e3779b97f4a7c15u, digest = 0xcbf29ce484222325u;
  const auto mix = [&digest](double v) {
    digest ^= std::bit_cast<std::uint64_t>(v);
    digest *= 0x100000001b3u;
  };
  for (int i = 0; i < 8192; ++i) {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    volatile double u = static_cast<double>(state >> 11) * 0x1p-53;  // [0, 1)
    const double x = u;
    mix(sim::host_math::sin(library, x * 20.0 - 10.0));
    mix(sim::host_math::cos(library, x * 20.0 - 10.0));
    mix(sim::host_math::exp(library, x * 60.0 - 30.0));
    mix(sim::host_math::log(library, x * 100.0 + 1e-3));
    mix(sim::host_math::log10(library, 1.0 + x * 1e4));
    // libm: the erfc behind its normal_cdf, as digests recorded before `--math` existed took it.
    const double e = x * 20.0 - 10.0;
    mix(portable ? fw::math::normal_cdf_branching(-1.4142135623730951 * e) : std::erfc(e));
  }
#if defined(__GLIBC__)
  std::string name = std::string("glibc ") + gnu_get_libc_version();
#else
  std::string name = "libm";
#endif
  if (portable) name = "portable";
  char hex[24];
  std::snprintf(hex, sizeof hex, "#%016" PRIx64, digest);
  return name + " " + hex;
}

}  // namespace

const std::string& math_library(sim::MathLibrary library) {  // computed once each, when first asked for
  if (library == sim::MathLibrary::portable) {
    static const std::string portable = compute_math_library(library);
    return portable;
  }
  static const std::string libm = compute_math_library(library);
  return libm;
}

const std::string& math_library() { return math_library(sim::math_library_in_use()); }

BuildId this_build(sim::MathLibrary library) { return {build_commit(), build_compiler(), math_library(library)}; }

BuildId this_build() { return this_build(sim::math_library_in_use()); }

std::string build_description(sim::MathLibrary library) { return this_build(library).description(); }

std::string build_description() { return this_build().description(); }

}  // namespace lander::learn
