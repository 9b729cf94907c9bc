// Replays the embedded `lander record` stream (each observation the host's controller-in-the-loop
// run saw, and the command it gave) through this project's controller and compares every command
// bit for bit. Prints one JSON line; exits 0 only if all agree.
#include <cstdint>
#include <cstdio>

#include "controller.hpp"
#include "lander/fw/record_stream.hpp"

extern "C" const unsigned char consumer_stream[];
extern "C" const unsigned int consumer_stream_size;

int main() {
  if (!consumer::controller_start()) {
    std::puts("consumer: the controller refused the embedded policy");
    return 1;
  }
  namespace stream = lander::fw::record_stream;
  stream::Header header;
  const stream::StreamError bad = stream::read_header(consumer_stream, consumer_stream_size, header);
  if (bad != stream::StreamError::ok) {
    std::puts(bad == stream::StreamError::not_a_stream ? "consumer: the embedded file is not a `lander record` stream"
                                                       : "consumer: malformed stream");
    return 1;
  }
  const std::uint32_t count = header.count;
  unsigned mismatches = 0, faults = 0;
  for (std::uint32_t i = 0; i < count; ++i) {
    const stream::Record r = stream::record(consumer_stream, i);
    const lander::fw::Command c = consumer::controller_step(stream::observation(r), i);
    faults += c.status != lander::fw::kControlOk;
    if (stream::same_command(c, r)) continue;
    if (mismatches++ < 5) {
      std::printf("consumer: record %u: thrust %a rcs %a status %u, lander %a %a %u\n", i, c.thrust, c.rcs,
                  unsigned{c.status}, r.thrust, r.rcs, unsigned{r.status});
    }
  }
  std::printf("{\"records\":%u,\"faults\":%u,\"mismatches\":%u}\n", count, faults, mismatches);
  return mismatches == 0 && count > 0 && faults > 0 ? 0 : 1;
}
