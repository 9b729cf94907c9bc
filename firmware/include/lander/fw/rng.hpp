// The project's own random number generator and samplers: the same seed gives the same stream with
// every compiler, standard library and target (std:: distributions differ between libraries).
#pragma once
#include <cstdint>

#include "lander/fw/math.hpp"

namespace lander::fw {

// splitmix64: expands one 64-bit seed into well-mixed state words (Steele, Lea, Flood 2014).
constexpr std::uint64_t splitmix64(std::uint64_t& state) {
  state += 0x9E3779B97F4A7C15ULL;
  std::uint64_t z = state;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

// Derives an independent stream seed from a base seed and a stream number (worker, purpose).
constexpr std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t s = seed ^ (0xD1B54A32D192ED03ULL * (stream + 1));
  splitmix64(s);
  return splitmix64(s);
}

// xoshiro256** (Blackman, Vigna 2018): small state, fast, passes BigCrush.
class Rng {
 public:
  constexpr explicit Rng(std::uint64_t seed = 0) { reseed(seed); }

  constexpr void reseed(std::uint64_t seed) {
    std::uint64_t sm = seed;
    for (auto& word : s_) word = splitmix64(sm);
  }

  constexpr std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform on [0, 1) with 53 random bits.
  constexpr double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  // Uniform on the open interval (0, 1): never 0, never 1. (2^53 - 1) + 0.5 rounds to 2^53, so the
  // top draw (probability 2^-53) is mapped to the largest double below 1; every other value, and so
  // every stream the project has recorded, is unchanged.
  constexpr double uniform_open() {
    const double u = (static_cast<double>(next() >> 11) + 0.5) * 0x1.0p-53;
    return math::select(u < 1.0, u, 0x1.fffffffffffffp-1);  // not ?:, a branch on the Cortex-M4F
  }
  // Uniform on [lo, hi).
  constexpr double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  constexpr bool coin() { return (next() >> 63) != 0; }

  // Raw state, for checkpoints.
  struct State {
    std::uint64_t words[4];
  };
  constexpr State state() const { return State{{s_[0], s_[1], s_[2], s_[3]}}; }
  constexpr void set_state(const State& st) {
    for (int i = 0; i < 4; ++i) s_[i] = st.words[i];
  }

 private:
  static constexpr std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4]{};
};

}  // namespace lander::fw
