// What the fuzz targets share: a check that survives NDEBUG, the small configuration the seed
// blobs use, the small run the seed checkpoints come from, and the controller's promises checked on
// every command it returns.
#pragma once
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "lander/fw/controller.hpp"
#include "lander/fw/crc32.hpp"
#include "lander/learn/trainer.hpp"

// A violated promise must stop the fuzzer with a report (assert() is compiled out in release).
#define FUZZ_CHECK(cond)                                                                          \
  do {                                                                                            \
    if (!(cond)) {                                                                                \
      std::fprintf(stderr, "%s:%d: fuzz check failed: %s\n", __FILE__, __LINE__, #cond);        \
      std::abort();                                                                               \
    }                                                                                             \
  } while (0)

namespace lander::fuzz {

// The seed blobs' configuration: the paper's tile coder with a 2^8-row table, so blobs are a few KiB.
struct SmallConfig {
  static constexpr fw::TileCoderConfig value = [] {
    fw::TileCoderConfig c = fw::kPaperConfig;
    c.hash_bits = 8;
    return c;
  }();
};

// The status step() must report for this world-frame observation: non-finite if any input is NaN or
// infinite, out-of-range if a wrapping variable lies beyond the encoder's 2^30 tile widths (the mirror
// only flips signs, so it cannot change either).
inline std::uint8_t expected_status(const fw::TileCoderConfig& c, const fw::Observation& o) {
  std::uint8_t s = fw::kControlOk;
  for (int v = 0; v < fw::kVariables; ++v) {
    const double x = o[static_cast<std::size_t>(v)];
    const fw::VariableSpec& spec = c.variables[static_cast<std::size_t>(v)];
    if (!fw::math::is_finite(x)) {
      s |= fw::kControlNonFinite;
    } else if (spec.wraps) {
      const double q = x / spec.width;
      if (!(q <= fw::kMaxWrapTurns && q >= -fw::kMaxWrapTurns)) s |= fw::kControlOutOfRange;
    }
  }
  return s;
}

inline bool within(double v, double lo, double hi) { return v >= lo && v <= hi; }

// Steps `ctrl` through the observations and checks every command: finite; status exactly as
// expected; a valid command inside the blob's bounds in the policy's (mirrored) frame; a faulty
// input answered with the previous command (or the clamped fallback before any).
template <class Ctrl>
void fly_and_check(Ctrl& ctrl, const std::vector<fw::Observation>& observations) {
  const fw::PolicyView& p = ctrl.policy();
  const fw::TileCoderConfig& c = ctrl.layout().config;
  bool any_valid = false;
  fw::Command last{};
  for (const fw::Observation& o : observations) {
    const fw::Command cmd = ctrl.step(o);
    FUZZ_CHECK(fw::math::is_finite(cmd.thrust) && fw::math::is_finite(cmd.rcs));
    FUZZ_CHECK(cmd.status == expected_status(c, o));
    FUZZ_CHECK(within(cmd.thrust, p.thrust.a_min, p.thrust.a_max));
    // The command as applied, in the world frame (the reader only accepts symmetric RCS ranges, so
    // the mirrored one is inside too).
    FUZZ_CHECK(within(cmd.rcs, p.rcs.a_min, p.rcs.a_max));
    if (cmd.status == fw::kControlOk) {
      any_valid = true;
      last = cmd;
    } else if (any_valid) {
      FUZZ_CHECK(cmd.thrust == last.thrust && cmd.rcs == last.rcs);
    }
  }
}

// The run whose checkpoints fuzz_checkpoint reads (and make_fuzz_corpus writes as seeds): one
// worker and a 2^8-row table, so a checkpoint is about 5 KiB.
inline learn::TrainOptions small_run_options() {
  learn::TrainOptions o;
  o.episodes = 2000;
  o.seed = 3;
  o.coder.hash_bits = 8;
  o.checkpoint_every = 100;
  return o;
}

// Every index the last step wrote addresses a table row.
inline void check_indices(const std::uint32_t* indices, const fw::Layout& layout) {
  for (std::uint32_t i = 0; i < layout.active; ++i) FUZZ_CHECK(indices[i] < layout.table_size);
}

// The observations every accepted blob is flown on: ordinary states on both sides of x = 0, the
// clamp and wrap limits, and faulty inputs before and after a valid one (few: each costs an encode).
inline const std::vector<fw::Observation>& probe_observations() {
  static const std::vector<fw::Observation> probes = [] {
    const double inf = __builtin_inf(), nan = __builtin_nan("");
    return std::vector<fw::Observation>{
        {nan, 1, 0, 0, 0, 0},  // a fault before any valid command: the fallback
        {3, 4, 0.5, -1, 0.1, 0},
        {-12, 9, 2, -3, -0.4, 0.2},
        {-0.0, 2.882064, -0.0, -0.0, -0.0, -0.0},
        {1e300, -1e300, 4.9e-324, -2.2e-308, 1e9, -1e300},
        {5, 5, 0, -inf, 0, 0},
        {5, 5, 0, 0, 1.0e10, 0},  // theta beyond 2^30 tile widths of pi/2: out of range
    };
  }();
  return probes;
}

}  // namespace lander::fuzz
