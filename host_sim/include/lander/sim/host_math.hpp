// The elementary functions of the simulator and the learner, from one of two libraries, chosen for
// the whole process before it simulates (`--math`):
// - libm (the default): the C library's. Fast, and what the figures in docs/ were made with, but
//   its bits depend on the machine: glibc picks FMA or SSE2 code for the CPU at start-up.
// - portable: lander's own (fw::math, from +, -, *, / only), within 2 ulp of glibc's, and the same
//   bits on every CPU, compiler and C library, so a seed trains the same run everywhere.
// A process-wide choice rather than a parameter: a process runs one job, and every sim step reads it.
#pragma once
#include <atomic>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "lander/fw/math.hpp"

namespace lander::sim {

enum class MathLibrary : std::uint8_t { libm, portable };
std::string_view to_string(MathLibrary m);
std::optional<MathLibrary> parse_math_library(std::string_view name);

namespace detail {
inline std::atomic<MathLibrary> g_math_library{MathLibrary::libm};
inline std::mutex g_scopes_mutex;                     // guards the two below
inline int g_scopes = 0;                             // live ScopedMathLibrary objects
inline MathLibrary g_before_scopes = MathLibrary::libm;  // the library before the first of them
}  // namespace detail
// Set before any episode or training starts (the Hogwild workers read it unsynchronised in effect).
inline void use_math_library(MathLibrary m) { detail::g_math_library.store(m, std::memory_order_relaxed); }
inline MathLibrary math_library_in_use() { return detail::g_math_library.load(std::memory_order_relaxed); }

// Uses `m` while it lives (a Trainer holds one; tests). Several may live at once, in any order of
// destruction, if they hold the same library: the process's choice is restored when the last ends.
// One of the other library meanwhile would change what the first one's holder computes: refused
// (std::logic_error). Scopes may be created and destroyed on any threads at once (a library user's
// Trainers on several threads): the count and the check are one critical section.
class ScopedMathLibrary {
 public:
  explicit ScopedMathLibrary(MathLibrary m) {
    const std::lock_guard<std::mutex> lock(detail::g_scopes_mutex);
    if (detail::g_scopes == 0) {
      detail::g_before_scopes = math_library_in_use();
    } else if (m != math_library_in_use()) {
      throw std::logic_error("the math library is held as " + std::string(to_string(math_library_in_use())) +
                             " by a live Trainer: a Trainer of " + std::string(to_string(m)) +
                             " cannot live beside it");
    }
    ++detail::g_scopes;
    use_math_library(m);
  }
  ~ScopedMathLibrary() {
    const std::lock_guard<std::mutex> lock(detail::g_scopes_mutex);
    if (--detail::g_scopes == 0) use_math_library(detail::g_before_scopes);
  }
  ScopedMathLibrary(const ScopedMathLibrary&) = delete;
  ScopedMathLibrary& operator=(const ScopedMathLibrary&) = delete;
};

namespace host_math {
inline bool portable() { return math_library_in_use() == MathLibrary::portable; }
// Each function from a given library (the build digest computes both), and from the one in use.
inline double sin(MathLibrary m, double x) { return m == MathLibrary::portable ? fw::math::sin(x) : std::sin(x); }
inline double cos(MathLibrary m, double x) { return m == MathLibrary::portable ? fw::math::cos(x) : std::cos(x); }
inline double exp(MathLibrary m, double x) { return m == MathLibrary::portable ? fw::math::exp(x) : std::exp(x); }
inline double log(MathLibrary m, double x) { return m == MathLibrary::portable ? fw::math::log(x) : std::log(x); }
inline double log10(MathLibrary m, double x) {
  return m == MathLibrary::portable ? fw::math::log10(x) : std::log10(x);
}
inline double sin(double x) { return sin(math_library_in_use(), x); }
inline double cos(double x) { return cos(math_library_in_use(), x); }
inline double exp(double x) { return exp(math_library_in_use(), x); }
inline double log(double x) { return log(math_library_in_use(), x); }
inline double log10(double x) { return log10(math_library_in_use(), x); }
// The standard normal distribution function: 0.5 erfc(-x/sqrt 2) from libm.
inline double normal_cdf(double x) {
  return portable() ? fw::math::normal_cdf_branching(x) : 0.5 * std::erfc(-x * 0.70710678118654752440);
}
}  // namespace host_math

}  // namespace lander::sim
