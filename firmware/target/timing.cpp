// Instruction counts from CMSDK APB timer 0 under QEMU -icount shift=10 (see timing.hpp).
#include "lander/target/timing.hpp"

namespace lander::target {
namespace {

// CMSDK APB timer (Arm DDI 0479): a 32-bit down-counter on the peripheral clock.
struct CmsdkTimer {
  volatile std::uint32_t ctrl;    // bit 0: enable
  volatile std::uint32_t value;   // current count
  volatile std::uint32_t reload;  // loaded when the count reaches 0
  volatile std::uint32_t intstatus;
};
constexpr std::uintptr_t kTimer0 = 0x40000000u;
CmsdkTimer& timer0() { return *reinterpret_cast<CmsdkTimer*>(kTimer0); }

__attribute__((noinline)) void empty_probe(void*) { asm volatile(""); }

std::uint32_t g_calibration = 0;
bool g_calibrated = false;

}  // namespace

void timer_start() {
  CmsdkTimer& t = timer0();
  t.ctrl = 0;
  t.reload = 0xFFFFFFFFu;
  t.value = 0xFFFFFFFFu;
  t.ctrl = 1;
}

std::uint32_t timer_ticks() { return 0xFFFFFFFFu - timer0().value; }

// Two reads of the counter around the call; the volatile reads cannot move across the opaque call.
__attribute__((noinline)) std::uint32_t measure_ticks(Probe fn, void* context) {
  CmsdkTimer& t = timer0();
  const std::uint32_t start = t.value;
  fn(context);
  const std::uint32_t end = t.value;
  return start - end;  // a down-counter; modulo 2^32 across one wrap
}

std::uint32_t calibration_instructions() {
  if (!g_calibrated) {
    g_calibration = ticks_to_instructions(measure_ticks(empty_probe, nullptr));
    g_calibrated = true;
  }
  return g_calibration;
}

std::uint32_t measure_instructions(Probe fn, void* context) {
  const std::uint32_t base = calibration_instructions();
  return ticks_to_instructions(measure_ticks(fn, context)) - base;
}

}  // namespace lander::target
