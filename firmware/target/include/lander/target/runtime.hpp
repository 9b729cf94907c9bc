// The target runtime of the processor-in-the-loop images: semihosting output and exit, and the
// stack high-water mark. Everything here is bare metal (no OS, no heap); it exists so that a firmware
// image can run under QEMU (or a debugger with semihosting) and report what it found.
#pragma once
#include <cstdint>

namespace lander::target {

// Exit codes of the images (the QEMU wrapper returns them to ctest).
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;  // a check of the image failed
inline constexpr int kExitFault = 3;   // HardFault or another unexpected exception

// Semihosting console (SYS_WRITE0 / SYS_WRITEC). Output is unbuffered: one trap per call.
void write(const char* text);
void write_char(char c);
void write_u64(std::uint64_t value);  // decimal
void write_i64(std::int64_t value);   // decimal
void write_hex(std::uint64_t value, int digits = 16);  // lower-case, zero padded, no prefix

// Ends the program with `code` (SYS_EXIT_EXTENDED; plain SYS_EXIT if the host lacks it).
[[noreturn]] void exit(int code);

// Stack: a region between __stack_bottom and __stack_top (linker script), painted with kStackPaint
// at reset. The deepest word that no longer holds the paint is the high-water mark.
inline constexpr std::uint32_t kStackPaint = 0xDEADBEEFu;  // not a repeated byte: never a memset
std::uint32_t stack_size();       // bytes reserved for the stack
std::uint32_t stack_peak();       // bytes between __stack_top and the deepest word written so far
std::uintptr_t stack_deepest();   // address of the deepest word written so far
// True if any word of the bottom 256 bytes of the stack lost its paint: the stack overflowed (or
// came within 256 bytes of it). Only written words are seen: a frame that skips over the whole band
// without writing to it goes unnoticed (an MPU guard region catches that on a real board).
bool stack_overflowed();
// Paints again below the caller's frame, so that the next stack_deepest() covers only what runs
// after this call.
void stack_repaint();
// The current stack pointer.
inline std::uintptr_t stack_pointer() {
  std::uintptr_t sp;
  asm volatile("mov %0, sp" : "=r"(sp));
  return sp;
}

}  // namespace lander::target
