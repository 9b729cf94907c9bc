// Golden vectors: fixed workloads whose results are frozen under tests/golden/ and compared bit for
// bit in every build (gcc, clang, sanitizers). `lander golden KIND` prints a file's fresh contents.
#pragma once
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "lander/fw/fnv.hpp"
#include "lander/fw/tile_coder.hpp"

namespace lander::learn {

// FNV-1a, 64 bit, over raw bytes: a digest of exact bits.
class Digest {
 public:
  void bytes(const void* data, std::size_t n);
  void f64(double v) { bytes(&v, sizeof v); }
  void u32(std::uint32_t v) { bytes(&v, sizeof v); }
  std::uint64_t value() const { return fnv_.h; }
  std::string hex() const;

 private:
  fw::Fnv1a64 fnv_;
};

std::string hex_double(double v);         // "%a": exact and portable
double parse_hex_double(std::string_view);  // inverse of hex_double

// The fixed states of the tile-coder golden file: ordinary, clipped, wrapped, boundary, non-finite.
std::vector<fw::Observation> golden_tile_states();
// One line per state: the state, the encode status and digests of its hashed indices; then the
// family weights. Paper configuration.
std::string golden_tiles();
// One line per seed: a scripted policy flown in the agent frame; a digest of every decision's
// observation and reward bits.
std::string golden_sim();
// One line per group of fw::arith_check: the digest of that group's double operations, computed by
// this platform (the host: IEEE 754). The Cortex-M images check their own arithmetic against it.
std::string golden_arith();

}  // namespace lander::learn
