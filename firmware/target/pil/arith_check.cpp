// The target's double arithmetic against the host's (IEEE 754): the digests of fw::arith_check's
// groups, compared with tests/golden/arith.txt. On a core without a double-precision FPU every
// operation here is a call into the soft-float library (and its lander fix, soft_double.cpp).
// The add and subtract groups run a second time through libgcc's GNU names for the same routines,
// __adddf3 and __subdf3, which lander_fw wraps too. Prints one JSON line naming the groups that
// differ.
#include <cstdint>

#include "golden_arith.hpp"
#include "lander/fw/arith_check.hpp"
#include "lander/target/runtime.hpp"

using namespace lander;
using namespace lander::target;
namespace ac = lander::fw::arith_check;

static_assert(kGoldenArithCount == ac::kGroups, "tests/golden/arith.txt is out of date: lander golden arith");

// The run-time ABI's helpers take and return doubles in core registers, whatever the float ABI.
extern "C" __attribute__((pcs("aapcs"))) double __adddf3(double, double);
extern "C" __attribute__((pcs("aapcs"))) double __subdf3(double, double);

namespace {
// Writes the names of the groups below `count` whose digests differ from the golden ones; returns
// how many.
int write_differing(const std::uint64_t* d, int count) {
  int failures = 0;
  for (int g = 0; g < count; ++g) {
    if (d[g] == kGoldenArith[g].digest) continue;
    write(failures++ ? ",\"" : "\"");
    write(kGoldenArith[g].group);
    write("\"");
  }
  return failures;
}
}  // namespace

int main() {
  std::uint64_t d[ac::kGroups];
  ac::digests(ac::kPlatformOps, d);
  ac::Ops gnu = ac::kPlatformOps;
  gnu.add = [](double a, double b) { return __adddf3(a, b); };
  gnu.sub = [](double a, double b) { return __subdf3(a, b); };
  std::uint64_t g[ac::kGroups];
  ac::digests(gnu, g);
  write("{\"image\":\"" LANDER_TARGET_IMAGE "\",\"cpu\":\"" LANDER_TARGET_CPU "\",\"groups\":");
  write_u64(ac::kGroups);
  write(",\"cases_per_group\":");
  write_u64(ac::kCasesPerGroup);
  write(",\"differing\":[");
  int failures = write_differing(d, ac::kGroups);
  write("],\"differing_through_adddf3_subdf3\":[");
  failures += write_differing(g, 2 * ac::kShifts);
  write("]}\n");
  return failures == 0 ? kExitOk : kExitFailed;
}
