// FNV-1a, 64 bit: the digest of exact bits used by the blob fingerprint, the golden files and the
// target checks. Constexpr, so the fingerprint can be computed at compile time.
#pragma once
#include <cstdint>

namespace lander::fw {

struct Fnv1a64 {
  std::uint64_t h = 0xCBF29CE484222325ULL;
  constexpr void byte(std::uint8_t b) {
    h ^= b;
    h *= 0x100000001B3ULL;
  }
  // The low `bytes` bytes of v, least significant first (a little-endian value's memory order).
  constexpr void little_endian(std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) byte(static_cast<std::uint8_t>(v >> (8 * i)));
  }
};

}  // namespace lander::fw
