// Processor-in-the-loop check of the tile coder: the firmware encoder, on the target, must produce
// the host's hashed indices bit for bit for every state of tests/golden/tiles.txt (compared by
// their FNV-1a digest), the same status bits, and the same family weights.
#include <bit>
#include <cstdint>

#include "golden_tiles.hpp"
#include "lander/fw/fnv.hpp"
#include "lander/fw/tile_coder.hpp"
#include "lander/target/runtime.hpp"

namespace {

using namespace lander;
using namespace lander::target;

constexpr const fw::Layout& kLayout = fw::kPaperLayout;
std::uint32_t g_indices[kLayout.active];  // .bss: the encoder's output is 9 KiB

// FNV-1a 64 over the indices' bytes, little-endian as on the host (learner/src/golden.cpp).
std::uint64_t digest(const std::uint32_t* v, std::uint32_t n) {
  fw::Fnv1a64 fnv;
  for (std::uint32_t i = 0; i < n; ++i) fnv.little_endian(v[i], 4);
  return fnv.h;
}

void write_observation(const fw::Observation& o) {
  for (double v : o) {
    write(" 0x");
    write_hex(std::bit_cast<std::uint64_t>(v), 16);
  }
}

}  // namespace

int main() {
  static_assert(kLayout.active == 2300, "the golden file is for the paper configuration");
  int state_failures = 0;
  for (int s = 0; s < golden::kTileStateCount; ++s) {
    const golden::TileState& g = golden::kTileStates[s];
    const std::uint8_t status = fw::encode(kLayout, g.observation, g_indices);
    const std::uint64_t d = digest(g_indices, kLayout.active);
    if (status != g.status || d != g.digest) {
      if (++state_failures <= 10) {
        write("MISMATCH state ");
        write_u64(static_cast<std::uint64_t>(s));
        write(" (bits");
        write_observation(g.observation);
        write("): status ");
        write_u64(status);
        write(" digest ");
        write_hex(d);
        write(", host status ");
        write_u64(g.status);
        write(" digest ");
        write_hex(g.digest);
        write("\n");
      }
    }
  }

  const fw::FamilyWeights w = fw::family_weights(kLayout);
  int weight_failures = 0;
  if (kLayout.family_count != golden::kWeightCount) {
    write("MISMATCH family count\n");
    ++weight_failures;
  } else {
    for (int f = 0; f < golden::kWeightCount; ++f) {
      const auto mine = std::bit_cast<std::uint64_t>(w.weight[static_cast<std::size_t>(f)]);
      const auto host = std::bit_cast<std::uint64_t>(golden::kWeights[f]);
      if (mine != host) {
        write("MISMATCH weight of family ");
        write_u64(static_cast<std::uint64_t>(f));
        write(": 0x");
        write_hex(mine);
        write(", host 0x");
        write_hex(host);
        write("\n");
        ++weight_failures;
      }
    }
  }
  const bool sum_ok = std::bit_cast<std::uint64_t>(w.sum) == std::bit_cast<std::uint64_t>(golden::kWeightSum);
  if (!sum_ok) {
    write("MISMATCH weight sum: 0x");
    write_hex(std::bit_cast<std::uint64_t>(w.sum));
    write(", host 0x");
    write_hex(std::bit_cast<std::uint64_t>(golden::kWeightSum));
    write("\n");
  }

  write("target_golden_tiles: " LANDER_TARGET_CPU ": ");
  write_u64(static_cast<std::uint64_t>(golden::kTileStateCount - state_failures));
  write("/");
  write_u64(static_cast<std::uint64_t>(golden::kTileStateCount));
  write(" states encode as on the host, ");
  write_u64(static_cast<std::uint64_t>(golden::kWeightCount - weight_failures));
  write("/");
  write_u64(static_cast<std::uint64_t>(golden::kWeightCount));
  write(" family weights and ");
  write(sum_ok ? "the weight sum match bit for bit\n" : "a DIFFERENT weight sum\n");
  return state_failures == 0 && weight_failures == 0 && sum_ok ? kExitOk : kExitFailed;
}
