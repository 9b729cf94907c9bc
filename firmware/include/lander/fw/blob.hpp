// The policy blob (format in docs/policy-blob.md): a frozen policy as one contiguous byte image, read
// in place (zero-copy, so it can sit in flash). read_blob() validates every field and returns a
// precise error value; no path through it reads outside [data, data + size), whatever the bytes.
#pragma once
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "lander/fw/fnv.hpp"
#include "lander/fw/tile_config.hpp"

namespace lander::fw {

static_assert(std::endian::native == std::endian::little, "policy blobs are read in place on little-endian targets");

inline constexpr std::uint8_t kBlobMagic[4] = {'L', 'L', 'P', 'B'};
inline constexpr std::uint16_t kBlobVersion = 1;
inline constexpr std::uint32_t kBlobByteOrder = 0x01020304u;  // reads back differently if byte-swapped
inline constexpr std::uint32_t kBlobHeaderBytes = 384;
inline constexpr std::uint32_t kBlobDirectoryEntryBytes = 48;
inline constexpr std::uint32_t kBlobMaxTables = 4;
inline constexpr std::uint32_t kBlobPayloadAlign = 64;
inline constexpr double kBlobMaxScale = 1e6;
inline constexpr std::uint32_t kBlobFlagTruncated = 1;  // the policy samples a truncated normal
inline constexpr std::uint32_t kBlobKnownFlags = kBlobFlagTruncated;

enum class BlobError : std::uint8_t {
  ok = 0,
  truncated,            // fewer bytes than the header or the size it declares
  bad_magic,            // not a policy blob
  unsupported_version,  // a format version this reader does not know
  wrong_byte_order,     // written big-endian
  bad_size,             // inconsistent sizes or offsets, or bytes beyond the declared end
  crc_mismatch,         // the bytes were changed after writing
  bad_config,           // the tile-coder description is invalid or disagrees with its fingerprint
  config_mismatch,      // valid, but not the configuration this controller was built for
  bad_bounds,           // action or sigma bounds not finite or not ordered
  bad_table,            // a table entry with an unknown name or type, a repeat, or a wrong length
  missing_table,        // no thrust_mu / rcs_mu table, or only one of the two sigma tables
  non_finite_weight,    // a NaN or infinite f32 weight
  scale_out_of_range,   // an i16 table's scale not finite and in (0, 1e6], or an f32 table's not 1
  not_loaded,           // (controller) step() before a successful load
  fused_multiply_add,   // (controller) compiled with floating-point contraction: not the learner's bits
};
const char* to_string(BlobError e);

enum class TableType : std::uint32_t { f32 = 1, i16 = 2 };
enum TableId : std::uint32_t { kThrustMu = 0, kRcsMu = 1, kThrustS = 2, kRcsS = 3 };
inline constexpr const char* kTableNames[kBlobMaxTables] = {"thrust_mu", "rcs_mu", "thrust_s", "rcs_s"};

struct ActionBounds {
  double a_min, a_max, sigma_min, sigma_max;
};

// One weight table inside the blob bytes.
struct TableView {
  TableType type = TableType::f32;
  double scale = 1.0;  // i16: weight = q * scale
  const std::uint8_t* data = nullptr;
  std::uint32_t entries = 0;

  float f32(std::uint32_t i) const {
    float v;
    std::memcpy(&v, data + 4u * i, sizeof v);
    return v;
  }
  std::int16_t i16(std::uint32_t i) const {
    std::int16_t v;
    std::memcpy(&v, data + 2u * i, sizeof v);
    return v;
  }
  double value(std::uint32_t i) const {
    return type == TableType::f32 ? static_cast<double>(f32(i)) : static_cast<double>(i16(i)) * scale;
  }
};

// A validated blob: everything a controller needs, pointing into the blob's bytes.
struct PolicyView {
  TileCoderConfig config{};
  std::uint64_t fingerprint = 0;
  ActionBounds thrust{}, rcs{};
  std::uint32_t flags = 0;
  bool truncated() const { return (flags & kBlobFlagTruncated) != 0; }
  std::uint32_t table_entries = 0;
  TableView tables[kBlobMaxTables]{};
  bool present[kBlobMaxTables]{};
  bool has_sigma() const { return present[kThrustS] && present[kRcsS]; }
};

// FNV-1a 64 over the configuration's fields in a fixed order (doubles by their bits): the
// configuration's identity in blobs and generated sources, computable at compile time.
constexpr std::uint64_t config_fingerprint(const TileCoderConfig& c) {
  Fnv1a64 fnv;
  auto mix = [&fnv](std::uint64_t v, int bytes) { fnv.little_endian(v, bytes); };
  auto mixd = [&mix](double d) { mix(std::bit_cast<std::uint64_t>(d), 8); };
  for (const VariableSpec& v : c.variables) {
    mixd(v.width);
    mixd(v.lo);
    mixd(v.hi);
    mix(static_cast<std::uint32_t>(v.tiles), 4);
    mix(static_cast<std::uint32_t>(v.offsets), 4);
    mix(v.wraps ? 1u : 0u, 1);
  }
  mix(c.subset_sizes, 1);
  mix(static_cast<std::uint32_t>(c.hash_bits), 4);
  mixd(c.exponent);
  mixd(c.lambda);
  mixd(c.gamma);
  mixd(c.threshold);
  return fnv.h;
}

// Field-by-field equality (fingerprints identify; this decides).
constexpr bool same_config(const TileCoderConfig& a, const TileCoderConfig& b) {
  for (int i = 0; i < kVariables; ++i) {
    const VariableSpec& x = a.variables[static_cast<std::size_t>(i)];
    const VariableSpec& y = b.variables[static_cast<std::size_t>(i)];
    if (std::bit_cast<std::uint64_t>(x.width) != std::bit_cast<std::uint64_t>(y.width) ||
        std::bit_cast<std::uint64_t>(x.lo) != std::bit_cast<std::uint64_t>(y.lo) ||
        std::bit_cast<std::uint64_t>(x.hi) != std::bit_cast<std::uint64_t>(y.hi) || x.tiles != y.tiles ||
        x.offsets != y.offsets || x.wraps != y.wraps) {
      return false;
    }
  }
  return a.subset_sizes == b.subset_sizes && a.hash_bits == b.hash_bits &&
         std::bit_cast<std::uint64_t>(a.exponent) == std::bit_cast<std::uint64_t>(b.exponent) &&
         std::bit_cast<std::uint64_t>(a.lambda) == std::bit_cast<std::uint64_t>(b.lambda) &&
         std::bit_cast<std::uint64_t>(a.gamma) == std::bit_cast<std::uint64_t>(b.gamma) &&
         std::bit_cast<std::uint64_t>(a.threshold) == std::bit_cast<std::uint64_t>(b.threshold);
}

// Validates the whole blob; on success fills `out` with views into `data` (which must outlive it).
BlobError read_blob(const std::uint8_t* data, std::size_t size, PolicyView& out);

// Byte offsets of the header fields (shared by the reader and the learner's writer).
namespace blob_layout {
inline constexpr std::uint32_t kMagic = 0, kVersion = 4, kHeaderBytes = 6, kByteOrder = 8, kTotalBytes = 12,
                               kFingerprint = 16, kPayloadOffset = 24, kPayloadBytes = 28, kVariableSpecs = 32,
                               kVariableBytes = 40, kSubsets = 272, kHashBits = 276, kExponent = 280,
                               kLambda = 288, kGamma = 296, kThreshold = 304, kThrustBounds = 312,
                               kRcsBounds = 344, kTableCount = 376, kTableEntries = 380,
                               kFlags = 273;  // one byte after the subsets; 274-275 are zero
// Directory entry (at kBlobHeaderBytes + i * kBlobDirectoryEntryBytes).
inline constexpr std::uint32_t kEntryName = 0, kEntryNameBytes = 16, kEntryType = 16, kEntryScale = 24,
                               kEntryOffset = 32, kEntryBytes = 36;
}  // namespace blob_layout

}  // namespace lander::fw
