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

inline fw::BlobError check(const std::vector<std::uint8_t>& b) {
  fw::PolicyView v;
  return fw::read_blob(b.data(), b.size(), v);
}

}  // namespace lander::test
