// Executes a permanently undefined instruction: a UsageFault, escalated to HardFault (the
// configurable faults are not enabled), which the runtime must report and turn into kExitFault.
#include "lander/target/runtime.hpp"

int main() {
  lander::target::write("target_fault_probe: executing UDF\n");
  asm volatile("udf #0");
  lander::target::write("target_fault_probe: UDF did not fault\n");
  return lander::target::kExitOk;  // the test expects kExitFault
}
