// Instruction count of one control step (Controller<PaperConfig>::step: mirror, encode, two table
// reads, clamp) on the target, over observations covering clipped, wrapped, mirrored and non-finite
// inputs; the encoding alone for the split; the stack high-water mark of the timed calls. Prints one
// JSON line; the ctest test target_timing adds the flash and RAM use from the map file.
#include <cstdint>
#include <iterator>

#include LANDER_POLICY_SOURCE
#include "lander/fw/controller.hpp"
#include "lander/target/runtime.hpp"
#include "lander/target/timing.hpp"
#include "timing_cases.hpp"

static_assert(lander::fw::same_config(lander_policy::Config::value, lander::fw::kPaperConfig),
              "target_timing measures the paper's configuration");

namespace {

using namespace lander;
using namespace lander::target;
using namespace lander::target::timing_cases;
using Ctrl = fw::Controller<fw::PaperConfig>;

Ctrl::Workspace g_workspace;
std::uint32_t g_encode_indices[Ctrl::kActive];


struct EncodeCall {
  fw::Observation observation;  // already mirrored, as step() hands it to the encoder
  std::uint8_t status;
};
__attribute__((noinline)) void encode_probe(void* context) {
  auto* call = static_cast<EncodeCall*>(context);
  call->status = fw::encode(Ctrl::kLayout, call->observation, g_encode_indices);
}

fw::Observation mirrored(const fw::Observation& o) {
  const double s = o[fw::kX] < 0.0 ? -1.0 : 1.0;
  return {s * o[0], o[1], s * o[2], o[3], s * o[4], s * o[5]};
}

}  // namespace

int main() {
  timer_start();
  make_non_finite();
  static Ctrl controller(g_workspace);
  const fw::BlobError e = controller.load(lander_policy::blob, lander_policy::blob_size);
  if (e != fw::BlobError::ok) {
    write("lander target: policy rejected: ");
    write(fw::to_string(e));
    write("\n");
    return kExitFailed;
  }
  const Category categories[] = {
      {"in_range", static_cast<int>(std::size(kInRange)), [](int i) -> const fw::Observation& { return kInRange[i]; }},
      {"clipped", static_cast<int>(std::size(kClipped)), [](int i) -> const fw::Observation& { return kClipped[i]; }},
      {"mirrored", static_cast<int>(std::size(kMirrored)), [](int i) -> const fw::Observation& { return kMirrored[i]; }},
      {"wrapped", static_cast<int>(std::size(kWrapped)), [](int i) -> const fw::Observation& { return kWrapped[i]; }},
      {"non_finite", kNonFiniteCount, [](int i) -> const fw::Observation& { return g_non_finite[i]; }},
  };
  Range step_all, encode_all;
  std::uint32_t statuses = 0;
  bool commands_ok = true;
  const std::uintptr_t sp = stack_pointer();
  stack_repaint();
  write("{\"image\":\"" LANDER_TARGET_IMAGE "\",\"cpu\":\"" LANDER_TARGET_CPU "\",\"board\":\"" LANDER_TARGET_BOARD
        "\",\"config\":\"paper\",\"categories\":{");
  for (std::size_t c = 0; c < std::size(categories); ++c) {
    Range r;
    for (int i = 0; i < categories[c].count; ++i) {
      StepCall<Ctrl> call{&controller, &categories[c].state(i), {}};
      const std::uint32_t n = measure_instructions(StepCall<Ctrl>::probe, &call);
      r.add(n);
      step_all.add(n);
      statuses |= 1u << call.command.status;
      const fw::ActionBounds& t = controller.policy().thrust;
      const fw::ActionBounds& q = controller.policy().rcs;
      commands_ok = commands_ok && call.command.thrust >= t.a_min && call.command.thrust <= t.a_max &&
                    call.command.rcs >= q.a_min && call.command.rcs <= q.a_max;
      EncodeCall enc{mirrored(categories[c].state(i)), 0};
      encode_all.add(measure_instructions(encode_probe, &enc));
    }
    write(c == 0 ? "\"" : ",\"");
    write(categories[c].name);
    write("\":{\"n\":");
    write_u64(r.count);
    write(",\"min\":");
    write_u64(r.min);
    write(",\"max\":");
    write_u64(r.max);
    write("}");
  }
  const std::uint32_t stack = static_cast<std::uint32_t>(sp - stack_deepest());
  write("}");
  write_field("steps", step_all.count);
  write_field("min_instructions", step_all.min);
  write_field("max_instructions", step_all.max);
  write_field("encode_instructions", encode_all.max);
  write_field("encode_min_instructions", encode_all.min);
  write_field("reads_and_rest_instructions", step_all.max - encode_all.max);
  write_field("calibration_instructions", calibration_instructions());
  write_field("stack_bytes", stack);
  write_field("stack_reserved_bytes", stack_size());
  write_field("status_bits_seen", statuses);
  write("}\n");
  // The run is valid when every command was in range and ok, non-finite and out-of-range all occurred.
  // Both counts must be one path (timing_cases::one_path).
  const bool one = one_path(step_all, "the step") & one_path(encode_all, "the encoding");
  return commands_ok && (statuses & 0x7u) == 0x7u && one ? kExitOk : kExitFailed;
}
