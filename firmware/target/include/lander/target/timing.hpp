// Exact instruction counts on QEMU: CMSDK APB timer 0 (0x40000000) counts down at the board's
// 25 MHz system clock, and QEMU's -icount shift=10 advances virtual time by 2^10 ns per instruction,
// so one instruction is 1024 / 40 = 25.6 ticks and instructions = (ticks * 5 + 64) / 128 (rounded to
// nearest; a tick count is within one tick of 25.6 x instructions, so the rounding is exact). The
// DWT cycle counter reads 0 on QEMU, so it is not used. On a real board the same timer API gives
// time, not instructions (docs/target.md).
#pragma once
#include <cstdint>

namespace lander::target {

// Starts timer 0 free-running from 0xFFFFFFFF (about 168 M instructions before it wraps).
void timer_start();
// Ticks elapsed since timer_start(), modulo 2^32.
std::uint32_t timer_ticks();

constexpr std::uint32_t ticks_to_instructions(std::uint32_t ticks) {
  return static_cast<std::uint32_t>((static_cast<std::uint64_t>(ticks) * 5u + 64u) / 128u);
}

using Probe = void (*)(void* context);

// Timer ticks across one call fn(context), harness included.
std::uint32_t measure_ticks(Probe fn, void* context);
// Instructions that fn(context) executes beyond a call of an empty function (`bx lr`) through the
// same harness: the harness, the call and the return cancel out (the empty-call calibration).
std::uint32_t measure_instructions(Probe fn, void* context);
// The harness's own count: instructions measured across an empty call.
std::uint32_t calibration_instructions();

}  // namespace lander::target
