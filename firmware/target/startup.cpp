// Cortex-M startup for the processor-in-the-loop images: vector table, reset handler, fault handler.
// Symbols come from the linker script (ld/sections.ld). Nothing here uses the heap.
#include <cstdint>

#include "lander/target/runtime.hpp"

extern "C" {
// Linker-script symbols: their addresses are the boundaries, they hold nothing.
extern std::uint32_t __stack_top[];
extern std::uint32_t __stack_bottom[];
extern std::uint32_t __data_start[];
extern std::uint32_t __data_end[];
extern const std::uint32_t __data_load[];
extern std::uint32_t __bss_start[];
extern std::uint32_t __bss_end[];
using InitFunction = void (*)();
extern const InitFunction __preinit_array_start[];
extern const InitFunction __preinit_array_end[];
extern const InitFunction __init_array_start[];
extern const InitFunction __init_array_end[];

// ISO C++ forbids calling main; the startup calls it under another name bound to the same symbol.
int lander_application_main() asm("main");
void Reset_Handler();
void lander_reset();
void lander_fault_entry();
[[noreturn]] void lander_fault_report(const std::uint32_t* frame, std::uint32_t exc_return);
}

namespace {

using Handler = void (*)();
constexpr int kSystemVectors = 15;  // after the initial stack pointer
constexpr int kExternalVectors = 48;  // the MPS2 images use fewer; spares go to the fault handler

// The first word is a data pointer and the rest are code pointers: a struct keeps both types
// without a cast between object and function pointers.
struct VectorTable {
  std::uint32_t* initial_sp;
  Handler system[kSystemVectors];
  Handler external[kExternalVectors];
};

}  // namespace

// The vector table at the start of the code region (VTOR resets to 0). Every exception but reset
// is unexpected in these images: all go to the reporting fault handler.
extern "C" __attribute__((section(".vectors"), used)) const VectorTable lander_vectors = {
    __stack_top,
    {
        Reset_Handler,       // 1 reset
        lander_fault_entry,  // 2 NMI
        lander_fault_entry,  // 3 HardFault
        lander_fault_entry,  // 4 MemManage
        lander_fault_entry,  // 5 BusFault
        lander_fault_entry,  // 6 UsageFault
        nullptr, nullptr, nullptr, nullptr,
        lander_fault_entry,  // 11 SVCall
        lander_fault_entry,  // 12 DebugMonitor
        nullptr,
        lander_fault_entry,  // 14 PendSV
        lander_fault_entry,  // 15 SysTick
    },
    {
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry, lander_fault_entry,
        lander_fault_entry, lander_fault_entry, lander_fault_entry,
    },
};

// Reset: the FPU must be on before the first floating-point instruction, and compiled C++ may use
// FP registers anywhere (even to copy memory), so this part is assembly. CPACR (0xE000ED88): full
// access to CP10 and CP11; DSB/ISB so the next instruction sees it.
extern "C" __attribute__((naked, noreturn)) void Reset_Handler() {
  asm volatile(
      "movw r0, #0xED88\n"
      "movt r0, #0xE000\n"
      "ldr r1, [r0]\n"
      "orr r1, r1, #(0xF << 20)\n"
      "str r1, [r0]\n"
      "dsb\n"
      "isb\n"
      "b lander_reset\n");
}

// The rest of the reset sequence, with the FPU on: .data from its load image, .bss to zero, the
// stack painted for the high-water mark, static constructors, main, and main's result as exit code.
extern "C" __attribute__((noreturn, used, noinline)) void lander_reset() {
  const std::uint32_t* src = __data_load;
  for (std::uint32_t* dst = __data_start; dst < __data_end;) *dst++ = *src++;
  for (std::uint32_t* dst = __bss_start; dst < __bss_end;) *dst++ = 0;
  lander::target::stack_repaint();
  for (const InitFunction* f = __preinit_array_start; f < __preinit_array_end; ++f) (*f)();
  for (const InitFunction* f = __init_array_start; f < __init_array_end; ++f) (*f)();
  const int code = lander_application_main();
  if (lander::target::stack_overflowed()) {
    lander::target::write("lander target: stack overflow: the paint at the bottom of the stack is gone\n");
    lander::target::exit(lander::target::kExitFault);
  }
  lander::target::exit(code);
}

// Any other exception: find the stacked frame (main or process stack, from EXC_RETURN bit 2) and
// report it. If the stack pointer has run below the stack (an overflow), the handler moves MSP back
// to the top of the stack first, so that the report itself can run. On the MPS2 boards the addresses
// below RAM read as zero and ignore writes, so an overflow is usually found by the lost paint at
// the bottom of the stack instead (lander_reset and the report check its bottom 256 bytes). A fault while stacking
// on a real part (nothing mapped below RAM) locks the core up; see docs/target.md.
extern "C" __attribute__((naked)) void lander_fault_entry() {
  asm volatile(
      "mov r1, lr\n"
      "tst lr, #4\n"
      "ite eq\n"
      "mrseq r0, msp\n"
      "mrsne r0, psp\n"
      "movw r2, #:lower16:__stack_bottom\n"
      "movt r2, #:upper16:__stack_bottom\n"
      "cmp r0, r2\n"
      "bhs 1f\n"
      "movw r2, #:lower16:__stack_top\n"
      "movt r2, #:upper16:__stack_top\n"
      "msr msp, r2\n"
      "1:\n"
      "b lander_fault_report\n");
}

namespace {
const char* exception_name(std::uint32_t number) {
  switch (number) {
    case 2: return "NMI";
    case 3: return "HardFault";
    case 4: return "MemManage";
    case 5: return "BusFault";
    case 6: return "UsageFault";
    case 11: return "SVCall";
    case 12: return "DebugMonitor";
    case 14: return "PendSV";
    case 15: return "SysTick";
    default: return "interrupt";
  }
}
std::uint32_t read_register(std::uintptr_t address) { return *reinterpret_cast<volatile std::uint32_t*>(address); }
}  // namespace

extern "C" __attribute__((noreturn, used)) void lander_fault_report(const std::uint32_t* frame, std::uint32_t exc_return) {
  using namespace lander::target;
  std::uint32_t ipsr;
  asm volatile("mrs %0, ipsr" : "=r"(ipsr));
  const std::uint32_t number = ipsr & 0x1FFu;
  const bool below = reinterpret_cast<std::uintptr_t>(frame) < reinterpret_cast<std::uintptr_t>(__stack_bottom);
  if (below || stack_overflowed()) {
    write("lander target: stack overflow (the stack pointer or the paint at the bottom of the stack)\n");
  }
  write("lander target: fault: exception ");
  write_u64(number);
  write(" (");
  write(exception_name(number));
  write(")");
  if (below) {  // the frame was stacked below the stack: its contents are lost
    write(" sp=0x");
    write_hex(reinterpret_cast<std::uintptr_t>(frame), 8);
  } else {
    write(" pc=0x");
    write_hex(frame[6], 8);
    write(" lr=0x");
    write_hex(frame[5], 8);
  }
  write(" exc_return=0x");
  write_hex(exc_return, 8);
  write(" cfsr=0x");
  write_hex(read_register(0xE000ED28), 8);  // configurable fault status
  write(" hfsr=0x");
  write_hex(read_register(0xE000ED2C), 8);
  write(" bfar=0x");
  write_hex(read_register(0xE000ED38), 8);
  write("\n");
  exit(kExitFault);
}
