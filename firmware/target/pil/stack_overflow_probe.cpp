// Recurses past the 64 KiB stack (about 100 KiB deep, then back), writing every byte of each frame:
// the runtime must notice the overflow (lost paint at the bottom of the stack, or a fault with the
// stack pointer below it) and end the run with kExitFault.
#include "lander/target/runtime.hpp"

namespace {
volatile int g_sink;
__attribute__((noinline)) int deep(int n) {
  volatile char frame[256];  // volatile: every byte is really written
  for (int i = 0; i < 256; ++i) frame[i] = static_cast<char>(n + i);
  g_sink = frame[n % 256];
  return n == 0 ? 0 : deep(n - 1) + frame[0];
}
}  // namespace

int main() {
  lander::target::write("target_stack_overflow_probe: recursing 400 x 256 bytes\n");
  return deep(400) == -1 ? lander::target::kExitFailed : lander::target::kExitOk;
}
