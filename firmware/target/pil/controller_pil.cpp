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
#include "lander/fw/record_stream.hpp"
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
namespace record_stream = fw::record_stream;

Ctrl::Workspace g_workspace;

}  // namespace

int main() {
  timer_start();
  record_stream::Header header;
  const record_stream::StreamError bad = record_stream::read_header(lander_stream, lander_stream_size, header);
  if (bad != record_stream::StreamError::ok) {
    write(bad == record_stream::StreamError::not_a_stream ? "lander target: not an observation stream\n"
                                                          : "lander target: malformed observation stream\n");
    return kExitFailed;
  }
  const std::uint32_t count = header.count;
  const bool stochastic = header.mode == 1;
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
    const record_stream::Record r = record_stream::record(lander_stream, i);
    const fw::Observation obs = record_stream::observation(r);
    StepCall<Ctrl> call{&controller, &obs, {}};
    instructions.add(measure_instructions(StepCall<Ctrl>::probe, &call));
    const fw::Command& c = call.command;
    faults += c.status != fw::kControlOk;
    if (record_stream::same_command(c, r)) continue;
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
  const bool one = timing_cases::one_path(instructions, "the step");
  return mismatches == 0 && count > 0 && faults > 0 && one ? kExitOk : kExitFailed;
}
