// Semihosting (Arm's "Semihosting for AArch32 and AArch64", v2): a BKPT 0xAB traps to the debugger or
// to QEMU (-semihosting-config enable=on), with the operation in r0 and its argument in r1.
#include "lander/target/runtime.hpp"

extern "C" {
extern std::uint32_t __stack_top[];
extern std::uint32_t __stack_bottom[];
}

namespace lander::target {
namespace {

enum : std::uint32_t {
  kSysWriteC = 0x03,
  kSysWrite0 = 0x04,
  kSysExit = 0x18,
  kSysExitExtended = 0x20,
  kAdpStoppedApplicationExit = 0x20026,
  kAdpStoppedRunTimeErrorUnknown = 0x20023,
};

// Explicit moves instead of register variables: C++17 dropped the `register` keyword.
std::uint32_t semihost(std::uint32_t op, const void* arg) {
  std::uint32_t result;
  asm volatile(
      "mov r0, %1\n"
      "mov r1, %2\n"
      "bkpt 0xAB\n"
      "mov %0, r0\n"
      : "=r"(result)
      : "r"(op), "r"(arg)
      : "r0", "r1", "memory");
  return result;
}

}  // namespace

void write(const char* text) { semihost(kSysWrite0, text); }

void write_char(char c) { semihost(kSysWriteC, &c); }

void write_u64(std::uint64_t value) {
  char buf[21];
  char* p = buf + sizeof buf - 1;
  *p = '\0';
  do {
    *--p = static_cast<char>('0' + value % 10u);
    value /= 10u;
  } while (value != 0);
  write(p);
}

void write_i64(std::int64_t value) {
  if (value < 0) {
    write_char('-');
    write_u64(~static_cast<std::uint64_t>(value) + 1u);  // also right for INT64_MIN
  } else {
    write_u64(static_cast<std::uint64_t>(value));
  }
}

void write_hex(std::uint64_t value, int digits) {
  char buf[17];
  if (digits < 1) digits = 1;
  if (digits > 16) digits = 16;
  buf[digits] = '\0';
  for (int i = digits - 1; i >= 0; --i) {
    buf[i] = "0123456789abcdef"[value & 0xFu];
    value >>= 4;
  }
  write(buf);
}

void exit(int code) {
  // SYS_EXIT_EXTENDED carries the status itself; hosts without it return, and SYS_EXIT can only
  // tell success from failure.
  const std::uint32_t block[2] = {kAdpStoppedApplicationExit, static_cast<std::uint32_t>(code)};
  semihost(kSysExitExtended, block);
  const std::uint32_t reason = code == 0 ? kAdpStoppedApplicationExit : kAdpStoppedRunTimeErrorUnknown;
  semihost(kSysExit, reinterpret_cast<const void*>(static_cast<std::uintptr_t>(reason)));
  for (;;) asm volatile("bkpt 0");  // no semihosting host at all: stop here for a debugger
}

std::uint32_t stack_size() {
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(__stack_top) -
                                    reinterpret_cast<std::uintptr_t>(__stack_bottom));
}

std::uintptr_t stack_deepest() {
  const std::uint32_t* p = __stack_bottom;
  while (p < __stack_top && *p == kStackPaint) ++p;
  return reinterpret_cast<std::uintptr_t>(p);
}

std::uint32_t stack_peak() {
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(__stack_top) - stack_deepest());
}

bool stack_overflowed() {
  constexpr int kGuardWords = 64;
  for (int i = 0; i < kGuardWords; ++i) {
    if (__stack_bottom[i] != kStackPaint) return true;
  }
  return false;
}

// Paints [__stack_bottom, sp): everything below this function's own frame, which is free. A plain
// loop of volatile stores, so the compiler cannot turn it into a library call that would run below
// sp, i.e. inside the area being painted.
__attribute__((noinline)) void stack_repaint() {
  const std::uintptr_t sp = stack_pointer();
  for (volatile std::uint32_t* p = __stack_bottom; reinterpret_cast<std::uintptr_t>(p) < sp; ++p) *p = kStackPaint;
}

}  // namespace lander::target
