// Test support for editing policy blobs on purpose: re-sealing the CRC after an edit, so the edit
// reaches the reader's checks behind the CRC, and reading a blob back to its error value.
#pragma once
#include <cstdint>
#include <cstring>
#include <vector>

#include "lander/fw/blob.hpp"
#include "lander/fw/crc32.hpp"

namespace lander::test {

// Recomputes the trailing CRC-32 over everything before it.
inline void reseal(std::vector<std::uint8_t>& b) {
  const std::uint32_t crc = fw::crc32_update(0, b.data(), b.size() - 4);
  std::memcpy(b.data() + b.size() - 4, &crc, 4);
}

template <class T>
void poke(std::vector<std::uint8_t>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof v);
}

// Gives every variable of blob b (written for configuration base) fw::kMaxTiles tiles and keeps only
// the 4-D family: each of its tilings then has 2^64 tiles, a count that once wrapped to a small
// number and passed. The fingerprint is the new configuration's, the CRC resealed: only the
// configuration check can refuse it. Returns the configuration written.
inline fw::TileCoderConfig widen_to_overflowing_tiles(std::vector<std::uint8_t>& b, fw::TileCoderConfig base) {
  using namespace fw::blob_layout;
  for (int v = 0; v < fw::kVariables; ++v) {
    base.variables[static_cast<std::size_t>(v)].tiles = fw::kMaxTiles;
    poke<std::int32_t>(b, kVariableSpecs + static_cast<std::uint32_t>(v) * kVariableBytes + 24, fw::kMaxTiles);
  }
  base.subset_sizes = fw::subset_bits({4});
  b[kSubsets] = base.subset_sizes;
  poke<std::uint64_t>(b, kFingerprint, fw::config_fingerprint(base));
  reseal(b);
  return base;
}

inline fw::BlobError check(const std::vector<std::uint8_t>& b) {
  fw::PolicyView v;
  return fw::read_blob(b.data(), b.size(), v);
}

}  // namespace lander::test
