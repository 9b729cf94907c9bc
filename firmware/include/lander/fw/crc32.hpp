// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320): the checksum of policy blobs and training
// checkpoints. Table built at compile time; no heap.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>

namespace lander::fw {

namespace detail {
constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
inline constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();
}  // namespace detail

// Incremental: crc32_update(crc32_update(0, a), b) == crc32 of a followed by b.
constexpr std::uint32_t crc32_update(std::uint32_t crc, const std::uint8_t* data, std::size_t size) {
  crc = ~crc;
  for (std::size_t i = 0; i < size; ++i) crc = detail::kCrcTable[(crc ^ data[i]) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

}  // namespace lander::fw
