// Replays the embedded `lander record` stream (each observation the host's controller-in-the-loop
// run saw, and the command it gave) through this project's controller and compares every command
// bit for bit. Prints one JSON line; exits 0 only if all agree.
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "controller.hpp"

extern "C" const unsigned char consumer_stream[];
extern "C" const unsigned int consumer_stream_size;

namespace {

// The stream's record (learner/cli/cmd_policy.cpp, `lander record`).
struct Record {
  double obs[6], thrust, rcs;
  std::uint8_t status, pad[7];
};
static_assert(sizeof(Record) == 72);

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

int main() {
  if (!consumer::controller_start()) {
    std::puts("consumer: the controller refused the embedded policy");
    return 1;
  }
  std::uint32_t version = 0, count = 0;
  if (consumer_stream_size < 16 || std::memcmp(consumer_stream, "LLOS", 4) != 0) {
    std::puts("consumer: the embedded file is not a `lander record` stream");
    return 1;
  }
  std::memcpy(&version, consumer_stream + 4, 4);
  std::memcpy(&count, consumer_stream + 8, 4);
  if (version != 1 || 16 + std::uint64_t{count} * sizeof(Record) != consumer_stream_size) {
    std::puts("consumer: malformed stream");
    return 1;
  }
  unsigned mismatches = 0, faults = 0;
  for (std::uint32_t i = 0; i < count; ++i) {
    Record r;
    std::memcpy(&r, consumer_stream + 16 + std::size_t{i} * sizeof(Record), sizeof r);
    const lander::fw::Observation obs{r.obs[0], r.obs[1], r.obs[2], r.obs[3], r.obs[4], r.obs[5]};
    const lander::fw::Command c = consumer::controller_step(obs, i);
    faults += c.status != lander::fw::kControlOk;
    if (same_bits(c.thrust, r.thrust) && same_bits(c.rcs, r.rcs) && c.status == r.status) continue;
    if (mismatches++ < 5) {
      std::printf("consumer: record %u: thrust %a rcs %a status %u, lander %a %a %u\n", i, c.thrust, c.rcs,
                  unsigned{c.status}, r.thrust, r.rcs, unsigned{r.status});
    }
  }
  std::printf("{\"records\":%u,\"faults\":%u,\"mismatches\":%u}\n", count, faults, mismatches);
  return mismatches == 0 && count > 0 && faults > 0 ? 0 : 1;
}
