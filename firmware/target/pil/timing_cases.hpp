// Observations that take every path of the encoder and the controller, for the timing images:
// in range, clipped, mirrored (x < 0), wrapped and beyond-wrap theta, non-finite; plus the small
// bookkeeping the timing and processor-in-the-loop images share.
#pragma once
#include <cstdint>
#include <iterator>

#include "lander/fw/controller.hpp"
#include "lander/fw/math.hpp"
#include "lander/fw/tile_coder.hpp"
#include "lander/target/runtime.hpp"

namespace lander::target::timing_cases {

using fw::Observation;

constexpr double kPi = fw::math::kPi;
constexpr double kNaN = fw::math::kNaN;
constexpr double kInf = fw::math::kInf;

constexpr Observation kInRange[] = {
    {12.0, 10.0, 0.5, -0.5, 0.1, 0.05},   {0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
    {29.9, 19.9, 7.9, -7.9, 3.0, 1.5},    {1.25, 3.5, -5.75, 7.5, -2.0, -1.0},
    {25.0, 2.0, -1.0, -3.0, 6.2, 0.3},    {7.5, 15.0, 2.0, -2.0, -kPi, kPi / 6},
};
constexpr Observation kClipped[] = {
    {45.0, 10.0, 0.5, -0.5, 0.1, 0.05},   {12.0, -3.0, 0.5, -0.5, 0.1, 0.05},
    {12.0, 25.0, 0.5, -0.5, 0.1, 0.05},   {12.0, 10.0, 12.0, -12.0, 0.1, 0.05},
    {12.0, 10.0, 0.5, -0.5, 0.1, 3.0},    {12.0, 10.0, 0.5, -0.5, 0.1, -3.0},
    {30.0, 20.0, 8.0, -8.0, 0.1, kPi / 2}, {1e9, 1e9, 1e6, -1e6, 0.1, -1e3},
    {1e300, -1e300, 1e300, -1e300, 0.1, 1e300},
};
constexpr Observation kMirrored[] = {
    {-12.0, 10.0, 0.5, -0.5, 0.1, 0.05},  {-0.0, 10.0, -0.5, 0.5, -0.1, -0.05},
    {-29.9, 19.9, 7.9, -7.9, 3.0, 1.5},   {-45.0, 5.0, -3.0, -1.0, -0.4, 0.2},
};
constexpr Observation kWrapped[] = {
    {12.0, 10.0, 0.5, -0.5, 7.0, 0.05},          {12.0, 10.0, 0.5, -0.5, -7.0, 0.05},
    {12.0, 10.0, 0.5, -0.5, 100.0, 0.05},        {12.0, 10.0, 0.5, -0.5, -1e6, 0.05},
    {12.0, 10.0, 0.5, -0.5, 1e9, 0.05},          {12.0, 10.0, 0.5, -0.5, 2 * kPi, 0.05},
    {12.0, 10.0, 0.5, -0.5, 0x1.0p31 * kPi, 0.05},  // beyond 2^30 turns: kEncodeOutOfRange
    {12.0, 10.0, 0.5, -0.5, -1e300, 0.05},
};

constexpr int kNonFiniteCount = 3 * fw::kVariables;
inline Observation g_non_finite[kNonFiniteCount];  // each variable NaN, +inf, -inf in turn

// Fills g_non_finite: each variable NaN, +inf and -inf in turn, the others ordinary.
inline void make_non_finite() {
  const double specials[3] = {kNaN, kInf, -kInf};
  for (int v = 0; v < fw::kVariables; ++v) {
    for (int s = 0; s < 3; ++s) {
      Observation o{12.0, 10.0, 0.5, -0.5, 0.1, 0.05};
      o[static_cast<std::size_t>(v)] = specials[s];
      g_non_finite[3 * v + s] = o;
    }
  }
}

struct Range {
  std::uint32_t min = 0xFFFFFFFFu;
  std::uint32_t max = 0;
  std::uint32_t count = 0;
  void add(std::uint32_t v) {
    min = v < min ? v : min;
    max = v > max ? v : max;
    ++count;
  }
};

// Optimised, the encoder and the step take one instruction path whatever the input or the draw
// (SPEC 6), so the timing and processor-in-the-loop images fail when their counts differ.
// Unoptimised code branches on the bool of every comparison; there the range is only reported.
#if defined(__OPTIMIZE__)
inline constexpr bool kRequireOnePath = true;
#else
inline constexpr bool kRequireOnePath = false;
#endif

// Whether `r` satisfies that rule; says so on the console when it does not.
inline bool one_path(const Range& r, const char* what) {
  if (!kRequireOnePath || r.min == r.max) return true;
  write("lander target: ");
  write(what);
  write(" took ");
  write_u64(r.min);
  write(" to ");
  write_u64(r.max);
  write(" instructions: more than one path\n");
  return false;
}

// One control step as a probe for measure_instructions (called through a function pointer).
template <class Ctrl>
struct StepCall {
  Ctrl* controller;
  const Observation* observation;
  fw::Command command;
  __attribute__((noinline)) static void probe(void* context) {
    auto* call = static_cast<StepCall*>(context);
    call->command = call->controller->step(*call->observation);
  }
};

struct Category {
  const char* name;
  int count;
  const Observation& (*state)(int i);
};



inline void write_field(const char* key, std::uint64_t v) {
  write(",\"");
  write(key);
  write("\":");
  write_u64(v);
}

}  // namespace lander::target::timing_cases
