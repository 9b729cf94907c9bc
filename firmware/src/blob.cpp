#include "lander/fw/blob.hpp"

#include "lander/fw/crc32.hpp"
#include "lander/fw/math.hpp"

namespace lander::fw {

const char* to_string(BlobError e) {
  switch (e) {
    case BlobError::ok: return "ok";
    case BlobError::truncated: return "truncated: fewer bytes than the blob declares";
    case BlobError::bad_magic: return "wrong magic: not a lander policy blob";
    case BlobError::unsupported_version: return "unsupported format version";
    case BlobError::wrong_byte_order: return "wrong byte order (big-endian blob)";
    case BlobError::bad_size: return "inconsistent sizes or offsets";
    case BlobError::crc_mismatch: return "CRC mismatch: the blob is corrupt";
    case BlobError::bad_config: return "invalid tile-coder description";
    case BlobError::config_mismatch: return "configuration mismatch: exported for another tile-coder configuration";
    case BlobError::bad_bounds: return "invalid action or sigma bounds";
    case BlobError::bad_table: return "invalid weight table entry";
    case BlobError::missing_table: return "missing weight table";
    case BlobError::non_finite_weight: return "non-finite weight";
    case BlobError::scale_out_of_range: return "table scale out of range";
    case BlobError::not_loaded: return "no policy loaded";
    case BlobError::fused_multiply_add:
      return "the controller was compiled with fused multiply-adds: build it with -ffp-contract=off";
  }
  return "unknown error";
}

namespace {

using namespace blob_layout;

template <class T>
T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

bool all_zero(const std::uint8_t* p, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    if (p[i] != 0) return false;
  }
  return true;
}

bool bounds_ok(const ActionBounds& b) {
  return math::is_finite(b.a_min) && math::is_finite(b.a_max) && math::is_finite(b.sigma_min) &&
         math::is_finite(b.sigma_max) && b.a_min < b.a_max && 0.0 < b.sigma_min && b.sigma_min < b.sigma_max;
}

ActionBounds load_bounds(const std::uint8_t* p) {
  return {load<double>(p), load<double>(p + 8), load<double>(p + 16), load<double>(p + 24)};
}

}  // namespace

namespace {
BlobError parse(const std::uint8_t* data, std::size_t size, PolicyView& out) {
  if (data == nullptr || size < kBlobHeaderBytes) return BlobError::truncated;
  if (std::memcmp(data + kMagic, kBlobMagic, sizeof kBlobMagic) != 0) return BlobError::bad_magic;
  // The byte-order mark first: a big-endian writer's version 1 would read as 0x0100.
  const std::uint32_t order = load<std::uint32_t>(data + kByteOrder);
  if (order == 0x04030201u) return BlobError::wrong_byte_order;
  if (load<std::uint16_t>(data + kVersion) != kBlobVersion) return BlobError::unsupported_version;
  if (order != kBlobByteOrder) return BlobError::bad_size;
  if (load<std::uint16_t>(data + kHeaderBytes) != kBlobHeaderBytes) return BlobError::bad_size;
  const std::uint64_t total = load<std::uint32_t>(data + kTotalBytes);
  if (total > size) return BlobError::truncated;
  if (total != size || total < kBlobHeaderBytes + 4) return BlobError::bad_size;
  const std::uint32_t stored_crc = load<std::uint32_t>(data + total - 4);
  if (crc32_update(0, data, static_cast<std::size_t>(total - 4)) != stored_crc) return BlobError::crc_mismatch;

  // The tile-coder description, and its fingerprint.
  TileCoderConfig& c = out.config;
  for (int v = 0; v < kVariables; ++v) {
    const std::uint8_t* p = data + kVariableSpecs + static_cast<std::uint32_t>(v) * kVariableBytes;
    VariableSpec& s = c.variables[static_cast<std::size_t>(v)];
    s.width = load<double>(p);
    s.lo = load<double>(p + 8);
    s.hi = load<double>(p + 16);
    s.tiles = load<std::int32_t>(p + 24);
    s.offsets = load<std::int32_t>(p + 28);
    const std::uint8_t wraps = p[32];
    if (wraps > 1 || !all_zero(p + 33, kVariableBytes - 33)) return BlobError::bad_config;
    s.wraps = wraps == 1;
  }
  c.subset_sizes = data[kSubsets];
  c.hash_bits = load<std::int32_t>(data + kHashBits);
  c.exponent = load<double>(data + kExponent);
  c.lambda = load<double>(data + kLambda);
  c.gamma = load<double>(data + kGamma);
  c.threshold = load<double>(data + kThreshold);
  if (validate(c) != ConfigError::ok) return BlobError::bad_config;
  out.fingerprint = load<std::uint64_t>(data + kFingerprint);
  if (out.fingerprint != config_fingerprint(c)) return BlobError::bad_config;
  // Counts only: a Layout (8 KiB) and the exact trace capacity (a 10 KiB bigint) would not fit the
  // stack of a small target, and the controller needs neither here.
  const CoderSize layout = coder_size(c);
  if (!layout.ok()) return BlobError::bad_config;

  out.flags = data[kFlags];
  if ((out.flags & ~kBlobKnownFlags) != 0 || data[kFlags + 1] != 0 || data[kFlags + 2] != 0) return BlobError::bad_config;
  out.thrust = load_bounds(data + kThrustBounds);
  out.rcs = load_bounds(data + kRcsBounds);
  // The controller mirrors the RCS command (negates it for x < 0), so its range must be symmetric.
  if (!bounds_ok(out.thrust) || !bounds_ok(out.rcs) || out.rcs.a_min != -out.rcs.a_max) return BlobError::bad_bounds;

  // Directory and payload: every offset and length checked against the blob's bounds in 64 bits.
  const std::uint32_t count = load<std::uint32_t>(data + kTableCount);
  out.table_entries = load<std::uint32_t>(data + kTableEntries);
  if (count < 2 || count > kBlobMaxTables) return BlobError::bad_table;
  if (out.table_entries != layout.table_size) return BlobError::bad_table;
  const std::uint64_t payload = load<std::uint32_t>(data + kPayloadOffset);
  const std::uint64_t payload_bytes = load<std::uint32_t>(data + kPayloadBytes);
  const std::uint64_t directory_end = kBlobHeaderBytes + std::uint64_t{count} * kBlobDirectoryEntryBytes;
  if (payload < directory_end || payload % kBlobPayloadAlign != 0 || payload + payload_bytes + 4 != total ||
      !all_zero(data + directory_end, static_cast<std::size_t>(payload - directory_end))) {
    return BlobError::bad_size;
  }
  std::uint64_t starts[kBlobMaxTables] = {}, ends[kBlobMaxTables] = {};
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint8_t* e = data + kBlobHeaderBytes + i * kBlobDirectoryEntryBytes;
    // The name: NUL-terminated within its field, one of the four known tables, not repeated.
    std::uint32_t id = kBlobMaxTables;
    for (std::uint32_t t = 0; t < kBlobMaxTables; ++t) {
      const char* name = kTableNames[t];
      const std::size_t len = std::strlen(name);
      bool match = std::memcmp(e + kEntryName, name, len) == 0;
      for (std::size_t k = len; match && k < kEntryNameBytes; ++k) match = e[kEntryName + k] == 0;
      if (match) id = t;
    }
    if (id == kBlobMaxTables || out.present[id]) return BlobError::bad_table;
    TableView& t = out.tables[id];
    const std::uint32_t type = load<std::uint32_t>(e + kEntryType);
    if (type != static_cast<std::uint32_t>(TableType::f32) && type != static_cast<std::uint32_t>(TableType::i16)) {
      return BlobError::bad_table;
    }
    if (!all_zero(e + kEntryType + 4, kEntryScale - (kEntryType + 4)) ||
        !all_zero(e + kEntryBytes + 4, kBlobDirectoryEntryBytes - (kEntryBytes + 4))) {
      return BlobError::bad_table;
    }
    t.type = static_cast<TableType>(type);
    t.scale = load<double>(e + kEntryScale);
    const std::uint64_t offset = load<std::uint32_t>(e + kEntryOffset);
    const std::uint64_t bytes = load<std::uint32_t>(e + kEntryBytes);
    const std::uint64_t element = t.type == TableType::f32 ? 4 : 2;
    if (bytes != element * out.table_entries || offset % kBlobPayloadAlign != 0) return BlobError::bad_table;
    if (offset < payload || offset + bytes > payload + payload_bytes) return BlobError::bad_size;
    if (t.type == TableType::f32 ? t.scale != 1.0
                                 : !(math::is_finite(t.scale) && t.scale > 0.0 && t.scale <= kBlobMaxScale)) {
      return BlobError::scale_out_of_range;
    }
    t.data = data + offset;
    t.entries = out.table_entries;
    out.present[id] = true;
    starts[i] = offset;
    ends[i] = offset + bytes;
  }
  // The tables tile the payload in some order: no two overlap, and what lies between them is zero.
  std::uint64_t covered_to = payload;
  for (std::uint32_t placed = 0; placed < count; ++placed) {
    std::uint32_t next = count;
    for (std::uint32_t i = 0; i < count; ++i) {
      if (starts[i] >= covered_to && (next == count || starts[i] < starts[next])) next = i;
    }
    if (next == count) return BlobError::bad_size;  // a table starts inside an earlier one
    if (!all_zero(data + covered_to, static_cast<std::size_t>(starts[next] - covered_to))) return BlobError::bad_size;
    covered_to = ends[next];
  }
  if (!all_zero(data + covered_to, static_cast<std::size_t>(payload + payload_bytes - covered_to))) {
    return BlobError::bad_size;
  }
  if (!out.present[kThrustMu] || !out.present[kRcsMu] || out.present[kThrustS] != out.present[kRcsS]) {
    return BlobError::missing_table;
  }
  for (std::uint32_t id = 0; id < kBlobMaxTables; ++id) {
    if (!out.present[id] || out.tables[id].type != TableType::f32) continue;
    const TableView& t = out.tables[id];
    for (std::uint32_t i = 0; i < t.entries; ++i) {
      if (!math::is_finite(static_cast<double>(t.f32(i)))) return BlobError::non_finite_weight;
    }
  }
  return BlobError::ok;
}
}  // namespace

BlobError read_blob(const std::uint8_t* data, std::size_t size, PolicyView& out) {
  out = PolicyView{};
  const BlobError e = parse(data, size, out);
  if (e != BlobError::ok) out = PolicyView{};  // nothing half-validated escapes
  return e;
}

}  // namespace lander::fw
