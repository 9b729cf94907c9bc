// Checks the target runtime itself: .data copied, .bss zeroed, static constructors run, FPU on,
// stack painted; and the instruction-count formula of timing.hpp, on code of known length.
#include <bit>
#include <cstdint>

#include "lander/target/runtime.hpp"
#include "lander/target/timing.hpp"

extern "C" {
extern const std::uint32_t __tables_region_start[];
extern const std::uint32_t __tables_region_end[];
}

namespace {

using namespace lander::target;

// A constant table in the .tables section (the TABLES region: PSRAM on the AN500, SSRAM on the AN386).
__attribute__((section(".tables"), used)) const std::uint32_t kTable[4] = {0x0BADF00Du, 1u, 2u, 3u};

volatile std::uint32_t g_data_word = 0x12345678u;  // .data: must come from the load image
volatile std::uint32_t g_bss_words[64];           // .bss: must be zero

// Initialised from a volatile read, so the compiler cannot turn it into static initialisation:
// it needs the startup's constructor call.
struct Constructed {
  Constructed() : value(g_data_word + 1u) {}
  std::uint32_t value;
};
Constructed g_constructed;

int g_failures = 0;
void check(bool ok, const char* what) {
  write(ok ? "  ok    " : "  FAIL  ");
  write(what);
  write("\n");
  if (!ok) ++g_failures;
}

__attribute__((noinline)) void empty(void*) { asm volatile(""); }
__attribute__((noinline)) void nops100(void*) { asm volatile(".rept 100\n\tnop\n\t.endr"); }
__attribute__((noinline)) void nops1000(void*) { asm volatile(".rept 1000\n\tnop\n\t.endr"); }
// n >= 1 turns of subs + bne: exactly 2n instructions beyond the entry and exit code.
__attribute__((noinline)) void spin(void* context) {
  std::uint32_t n = *static_cast<const std::uint32_t*>(context);
  asm volatile(
      "1:\n\t"
      "subs %0, %0, #1\n\t"
      "bne 1b\n"
      : "+r"(n)
      :
      : "cc");
}

}  // namespace

int main() {
  write("target_runtime: " LANDER_TARGET_CPU " on " LANDER_TARGET_BOARD "\n");
  check(g_data_word == 0x12345678u, ".data initialised from its load image");
  bool zero = true;
  for (const volatile std::uint32_t& w : g_bss_words) zero = zero && w == 0;
  check(zero, ".bss zeroed");
  check(g_constructed.value == 0x12345679u, "static constructor ran");
  const std::uint32_t cpacr = *reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  check(((cpacr >> 20) & 0xFu) == 0xFu, "FPU enabled (CPACR CP10/CP11 full access)");
  volatile double a = 1.5;
  volatile double b = 2.25;
  check(a * b == 3.375, "double multiply");
  check(std::bit_cast<std::uint64_t>(__builtin_sqrt(a + b - 1.75)) == 0x3FF6A09E667F3BCDULL,
        "sqrt(2) correctly rounded");
  volatile float fa = 0.1f;
  check(std::bit_cast<std::uint32_t>(fa * 3.0f) == 0x3E99999Au, "single-precision multiply");
  const auto table = reinterpret_cast<std::uintptr_t>(&kTable[0]);
  check(table >= reinterpret_cast<std::uintptr_t>(__tables_region_start) &&
            table < reinterpret_cast<std::uintptr_t>(__tables_region_end),
        ".tables placed in the TABLES region");
  check(*static_cast<const volatile std::uint32_t*>(&kTable[0]) == 0x0BADF00Du, ".tables loaded");
  check(stack_size() == 64u * 1024u, "64 KiB stack reserved");
  const std::uint32_t peak = stack_peak();
  check(peak > 0 && peak < 1024, "stack painted, startup used under 1 KiB");

  timer_start();
  const std::uint32_t t0 = timer_ticks();
  const std::uint32_t t1 = timer_ticks();
  check(t1 > t0, "timer 0 runs");

  // Straight-line code: the formula and the calibration give the exact count.
  const std::uint32_t calib = calibration_instructions();
  write("  calibration (harness + empty call): ");
  write_u64(calib);
  write(" instructions\n");
  check(measure_instructions(empty, nullptr) == 0, "empty call measures 0");
  check(measure_instructions(nops100, nullptr) == 100, "100 nops measure 100");
  check(measure_instructions(nops1000, nullptr) == 1000, "1000 nops measure 1000");

  // A loop: every extra turn is exactly 2 instructions, and ticks are 25.6 per instruction. Each
  // reading of the counter is the virtual time in whole ticks, so a measurement is within one tick
  // of 25.6 x its instructions and a difference of two within two ticks: |5 dt - 128 di| < 10.
  // (The formula itself tolerates 12.8 ticks of error.)
  std::uint32_t one = 1;
  const std::uint32_t base = measure_instructions(spin, &one);
  const std::uint32_t base_ticks = measure_ticks(spin, &one);
  bool exact = true;
  bool rate = true;
  constexpr std::uint32_t kTurns[] = {2, 3, 7, 10, 100, 1000, 12345, 100000, 1000000};
  write("  turns  instructions  ticks\n  1  ");
  write_u64(base);
  write("  ");
  write_u64(base_ticks);
  write("\n");
  for (std::uint32_t n : kTurns) {
    const std::uint32_t ins = measure_instructions(spin, &n);
    const std::uint32_t ticks = measure_ticks(spin, &n);
    write("  ");
    write_u64(n);
    write("  ");
    write_u64(ins);
    write("  ");
    write_u64(ticks);
    write("\n");
    exact = exact && ins - base == 2u * (n - 1u);
    const std::int64_t dt = static_cast<std::int64_t>(ticks) - base_ticks;
    const std::int64_t err = 5 * dt - 128 * static_cast<std::int64_t>(2u * (n - 1u));
    rate = rate && err > -10 && err < 10;
  }
  check(exact, "each loop turn measures exactly 2 instructions");
  check(rate, "25.6 timer ticks per instruction (-icount shift=10, 25 MHz timer)");

  write(g_failures == 0 ? "target_runtime: all checks passed\n" : "target_runtime: FAILED\n");
  return g_failures == 0 ? kExitOk : kExitFailed;
}
