// Instruction count of one fw::encode call (paper configuration) on the target, over observations
// that take every path of the encoder: in range, clipped, mirrored range (x < 0, which the encoder
// clamps to 0; the controller mirrors first), wrapped and beyond-wrap theta, non-finite, and every
// state of the tile golden set. Prints one JSON line: min/max instructions overall and per
// category, the worst observation, the empty-call calibration and the stack high-water marks.
#include <cstdint>
#include <iterator>

#include "golden_tiles.hpp"
#include "lander/fw/math.hpp"
#include "lander/fw/tile_coder.hpp"
#include "lander/target/runtime.hpp"
#include "lander/target/timing.hpp"
#include "timing_cases.hpp"

namespace {

using namespace lander;
using namespace lander::target;
using fw::Observation;
using namespace lander::target::timing_cases;

constexpr const fw::Layout& kLayout = fw::kPaperLayout;
std::uint32_t g_indices[kLayout.active];

struct EncodeCall {
  const Observation* observation;
  std::uint32_t* indices;
  std::uint8_t status;
};

// The probe the harness times: exactly one encode call, plus storing its status.
__attribute__((noinline)) void encode_probe(void* context) {
  auto* call = static_cast<EncodeCall*>(context);
  call->status = fw::encode(kLayout, *call->observation, call->indices);
}

std::uint32_t g_statuses_seen = 0;
const char* g_worst_category = "";
int g_worst_index = -1;
Range g_all;

Range time_category(const Category& c) {
  Range r;
  for (int i = 0; i < c.count; ++i) {
    EncodeCall call{&c.state(i), g_indices, 0};
    const std::uint32_t n = measure_instructions(encode_probe, &call);
    g_statuses_seen |= 1u << call.status;
    r.add(n);
    if (n > g_all.max) {
      g_worst_category = c.name;
      g_worst_index = i;
    }
    g_all.add(n);
  }
  return r;
}

}  // namespace

int main() {
  stack_repaint();  // the high-water mark below covers main and what it calls
  timer_start();
  make_non_finite();

  const Category categories[] = {
      {"in_range", static_cast<int>(std::size(kInRange)), [](int i) -> const Observation& { return kInRange[i]; }},
      {"clipped", static_cast<int>(std::size(kClipped)), [](int i) -> const Observation& { return kClipped[i]; }},
      {"mirrored_range", static_cast<int>(std::size(kMirrored)), [](int i) -> const Observation& { return kMirrored[i]; }},
      {"wrapped", static_cast<int>(std::size(kWrapped)), [](int i) -> const Observation& { return kWrapped[i]; }},
      {"non_finite", kNonFiniteCount, [](int i) -> const Observation& { return g_non_finite[i]; }},
      {"golden", target::golden::kTileStateCount,
       [](int i) -> const Observation& { return target::golden::kTileStates[i].observation; }},
  };
  constexpr int kCategories = sizeof categories / sizeof categories[0];
  Range ranges[kCategories];

  // Stack of the timed calls alone: from the caller's stack pointer down to the deepest word.
  const std::uintptr_t sp = stack_pointer();
  const std::uint32_t peak_before = stack_peak();
  stack_repaint();
  for (int c = 0; c < kCategories; ++c) ranges[c] = time_category(categories[c]);
  const std::uint32_t encode_stack = static_cast<std::uint32_t>(sp - stack_deepest());
  const std::uint32_t peak = stack_peak() > peak_before ? stack_peak() : peak_before;

  write("{\"image\":\"target_encode_timing\",\"cpu\":\"" LANDER_TARGET_CPU "\",\"board\":\"" LANDER_TARGET_BOARD
        "\",\"config\":\"paper\"");
  write_field("active_features", kLayout.active);
  write_field("encodes", g_all.count);
  write_field("instructions_min", g_all.min);
  write_field("instructions_max", g_all.max);
  write(",\"worst\":\"");
  write(g_worst_category);
  write("#");
  write_u64(static_cast<std::uint64_t>(g_worst_index));
  write("\"");
  write_field("calibration_instructions", calibration_instructions());
  write(",\"categories\":{");
  for (int c = 0; c < kCategories; ++c) {
    write(c == 0 ? "\"" : ",\"");
    write(categories[c].name);
    write("\":{\"n\":");
    write_u64(ranges[c].count);
    write(",\"min\":");
    write_u64(ranges[c].min);
    write(",\"max\":");
    write_u64(ranges[c].max);
    write("}");
  }
  write("}");
  write_field("status_bits_seen", g_statuses_seen);
  write_field("encode_stack_bytes", encode_stack);
  write_field("stack_peak_bytes", peak);
  write_field("stack_size_bytes", stack_size());
  write("}\n");

  // Sanity: the timer ran, and every status (ok, non-finite, out of range) was exercised; one path.
  const bool ok = g_all.min > 0 && g_all.max >= g_all.min && (g_statuses_seen & 0x7u) == 0x7u &&
                  one_path(g_all, "the encoding");
  return ok ? kExitOk : kExitFailed;
}
