// The target's double arithmetic against the host's (IEEE 754): the digests of fw::arith_check's
// groups, compared with tests/golden/arith.txt. On a core without a double-precision FPU every
// operation here is a call into the soft-float library (and its lander fix, soft_double.cpp).
// Prints one JSON line naming the groups that differ.
#include <cstdint>

#include "golden_arith.hpp"
#include "lander/fw/arith_check.hpp"
#include "lander/target/runtime.hpp"

using namespace lander;
using namespace lander::target;
namespace ac = lander::fw::arith_check;

static_assert(kGoldenArithCount == ac::kGroups, "tests/golden/arith.txt is out of date: lander golden arith");

int main() {
  std::uint64_t d[ac::kGroups];
  ac::digests(ac::kPlatformOps, d);
  int failures = 0;
  write("{\"image\":\"" LANDER_TARGET_IMAGE "\",\"cpu\":\"" LANDER_TARGET_CPU "\",\"groups\":");
  write_u64(ac::kGroups);
  write(",\"cases_per_group\":");
  write_u64(ac::kCasesPerGroup);
  write(",\"differing\":[");
  for (int g = 0; g < ac::kGroups; ++g) {
    if (d[g] == kGoldenArith[g].digest) continue;
    write(failures++ ? ",\"" : "\"");
    write(kGoldenArith[g].group);
    write("\"");
  }
  write("]}\n");
  return failures == 0 ? kExitOk : kExitFailed;
}
