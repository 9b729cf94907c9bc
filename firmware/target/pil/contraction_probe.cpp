// Compiled with -ffp-contract=fast, where every other image has -ffp-contract=off: the check the
// controller's load() makes (fw::math::multiply_add_unfused) must see fused multiply-adds where the
// core has them for doubles (the Cortex-M7's FPv5-D16: load() then refuses to fly), and none where
// doubles are software routines (the Cortex-M4F), which never fuse.
#include "lander/fw/math.hpp"
#include "lander/target/runtime.hpp"

int main() {
  namespace target = lander::target;
  const bool unfused = lander::fw::math::multiply_add_unfused();
  const bool expected = LANDER_EXPECT_UNFUSED != 0;
  target::write("{\"image\":\"target_contraction_probe\",\"cpu\":\"" LANDER_TARGET_CPU "\",\"flags\":\"-ffp-contract=fast\",\"unfused\":");
  target::write(unfused ? "true" : "false");
  target::write(",\"expected\":");
  target::write(expected ? "true" : "false");
  target::write("}\n");
  return unfused == expected ? target::kExitOk : target::kExitFailed;
}
