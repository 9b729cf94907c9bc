// The observation/command stream of `lander record` (docs/target.md): each observation a host
// controller-in-the-loop run gave its controller and the command it got, for a target (or a
// firmware project) to replay through its own controller and compare bit for bit. Little-endian,
// as the host writes it: "LLOS", u32 version 1, u32 record count, u32 mode (0 greedy, 1 stochastic:
// the controller seeded as `record --seed` was), then the records. One definition for the writer
// (`lander record`) and every reader.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "lander/fw/controller.hpp"

namespace lander::fw::record_stream {

inline constexpr char kMagic[4] = {'L', 'L', 'O', 'S'};
inline constexpr std::uint32_t kVersion = 1;
inline constexpr std::size_t kHeaderBytes = 16;

struct Record {
  double obs[6], thrust, rcs;
  std::uint8_t status, pad[7];
};
static_assert(sizeof(Record) == 72, "the stream's record is 72 bytes");

enum class StreamError { ok, not_a_stream, malformed };

struct Header {
  std::uint32_t count = 0;
  std::uint32_t mode = 0;  // 0 greedy, 1 stochastic
};

// Checks that `bytes` hold one whole stream of this version and reads its header.
inline StreamError read_header(const unsigned char* bytes, std::size_t size, Header& header) {
  if (size < kHeaderBytes || std::memcmp(bytes, kMagic, sizeof kMagic) != 0) return StreamError::not_a_stream;
  std::uint32_t version = 0;
  std::memcpy(&version, bytes + 4, 4);
  std::memcpy(&header.count, bytes + 8, 4);
  std::memcpy(&header.mode, bytes + 12, 4);
  if (version != kVersion || header.mode > 1 || kHeaderBytes + std::uint64_t{header.count} * sizeof(Record) != size) {
    return StreamError::malformed;
  }
  return StreamError::ok;
}

// Record i of a stream read_header() accepted (i < its count).
inline Record record(const unsigned char* bytes, std::uint32_t i) {
  Record r;
  std::memcpy(&r, bytes + kHeaderBytes + std::size_t{i} * sizeof(Record), sizeof r);
  return r;
}

inline Observation observation(const Record& r) { return {r.obs[0], r.obs[1], r.obs[2], r.obs[3], r.obs[4], r.obs[5]}; }

// The same command bit for bit (the same NaN payloads, the sign of zero), status included.
inline bool same_command(const Command& c, const Record& r) {
  const auto same_bits = [](double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  return same_bits(c.thrust, r.thrust) && same_bits(c.rcs, r.rcs) && c.status == r.status;
}

}  // namespace lander::fw::record_stream
