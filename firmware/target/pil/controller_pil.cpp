// Processor-in-the-loop: the host's controller-in-the-loop run recorded every observation its
// controller saw and every command it gave (`lander record`); this image replays the observations
// through the same controller, built for the target, and requires equal commands, bit for bit.
// The policy is the `lander export --cpp` source of the blob (LANDER_POLICY_SOURCE), the stream is
// embedded with lander_embed_file (symbol lander_stream). A stream recorded in the stochastic mode
// (`lander record --stochastic --seed S`) is replayed by a controller seeded with LANDER_PIL_SEED = S:
// the draws must agree bit for bit too. Every step's instructions are counted (QEMU -icount), so the
// run also gives the step's range over real flights.
#include <cstdint>
#include <cstring>

#include LANDER_POLICY_SOURCE
#include "lander/fw/controller.hpp"
#include "lander/target/runtime.hpp"
#include "lander/target/timing.hpp"
#include "timing_cases.hpp"


extern "C" const unsigned char lander_stream[];
extern "C" const unsigned int lander_stream_size;

namespace {

using namespace lander;
using namespace lander::target;
using Ctrl = fw::Controller<lander_policy::Config>;
using timing_cases::Range;
using timing_cases::StepCall;

Ctrl::Workspace g_workspace;

struct Record {
  double obs[6], thrust, rcs;
  std::uint8_t status, pad[7];
};
static_assert(sizeof(Record) == 72);

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

int main() {
  timer_start();
  std::uint32_t version = 0, count = 0, mode = 0;
  if (lander_stream_size < 16 || std::memcmp(lander_stream, "LLOS", 4) != 0) {
    write("lander target: not an observation stream\n");
    return kExitFailed;
  }
  std::memcpy(&version, lander_stream + 4, 4);
  std::memcpy(&count, lander_stream + 8, 4);
  std::memcpy(&mode, lander_stream + 12, 4);
  if (version != 1 || mode > 1 || 16 + std::uint64_t{count} * sizeof(Record) != lander_stream_size) {
    write("lander target: malformed observation stream\n");
    return kExitFailed;
  }
  const bool stochastic = mode == 1;
  Ctrl controller(g_workspace);
  const fw::BlobError e = controller.load(lander_policy::blob, lander_policy::blob_size,
                                          stochastic ? Ctrl::Mode::stochastic : Ctrl::Mode::greedy, LANDER_PIL_SEED);
  if (e != fw::BlobError::ok) {
    write("lander target: policy rejected: ");
    write(fw::to_string(e));
    write("\n");
    return kExitFailed;
  }
  std::uint32_t mismatches = 0, faults = 0;
  Range instructions;
  for (std::uint32_t i = 0; i < count; ++i) {
    Record r;
    std::memcpy(&r, lander_stream + 16 + i * sizeof(Record), sizeof r);
    const fw::Observation obs{r.obs[0], r.obs[1], r.obs[2], r.obs[3], r.obs[4], r.obs[5]};
    StepCall<Ctrl> call{&controller, &obs, {}};
    instructions.add(measure_instructions(StepCall<Ctrl>::probe, &call));
    const fw::Command& c = call.command;
    faults += c.status != fw::kControlOk;
    if (same_bits(c.thrust, r.thrust) && same_bits(c.rcs, r.rcs) && c.status == r.status) continue;
    if (mismatches++ < 5) {
      const auto hex = [](double v) {
        std::uint64_t bits;
        std::memcpy(&bits, &v, 8);
        write_hex(bits);
      };
      write("lander target: record ");
      write_u64(i);
      write(": thrust ");
      hex(c.thrust);
      write(" host ");
      hex(r.thrust);
      write(", rcs ");
      hex(c.rcs);
      write(" host ");
      hex(r.rcs);
      write(", status ");
      write_u64(c.status);
      write(" host ");
      write_u64(r.status);
      write("\n");
    }
  }
  write("{\"image\":\"" LANDER_TARGET_IMAGE "\",\"cpu\":\"" LANDER_TARGET_CPU "\",\"mode\":\"");
  write(stochastic ? "stochastic" : "greedy");
  write("\",\"records\":");
  write_u64(count);
  write(",\"faults\":");
  write_u64(faults);
  write(",\"mismatches\":");
  write_u64(mismatches);
  timing_cases::write_field("min_instructions", instructions.min);
  timing_cases::write_field("max_instructions", instructions.max);
  write("}\n");
  return mismatches == 0 && count > 0 && faults > 0 ? kExitOk : kExitFailed;
}
