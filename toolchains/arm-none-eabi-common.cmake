# Shared part of the Cortex-M toolchain files: Arm's GNU toolchain (Debian gcc-arm-none-eabi, newlib),
# bare metal, hard float. The including file sets LANDER_TARGET_CPU_FLAGS, LANDER_TARGET_BOARD
# (the QEMU machine) and LANDER_TARGET_MEMORY (the linker script of that board's memory map).
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_AR arm-none-eabi-ar)
set(CMAKE_RANLIB arm-none-eabi-ranlib)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy)
set(CMAKE_NM arm-none-eabi-nm)
# A bare-metal compiler cannot link a test program without a linker script and startup code.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# -ffp-contract=off: no fused multiply-add, so the target computes the host's bits (SPEC 3, DESIGN
# "Floating point"); never -ffast-math. Sections per function/object let --gc-sections drop the rest.
set(_lander_common "${LANDER_TARGET_CPU_FLAGS} -mthumb -ffunction-sections -fdata-sections -ffp-contract=off")
# No exceptions or RTTI; no thread-safe static guards (single core, no RTOS: the guards would pull
# in __cxa_guard_* for nothing).
set(CMAKE_C_FLAGS_INIT "${_lander_common}")
set(CMAKE_CXX_FLAGS_INIT "${_lander_common} -fno-exceptions -fno-rtti -fno-threadsafe-statics")
set(CMAKE_ASM_FLAGS_INIT "${_lander_common}")
# Own startup code (firmware/target), newlib-nano, no syscall stubs: any call that needs an OS
# (sbrk, write, ...) fails to link instead of silently doing nothing.
set(CMAKE_EXE_LINKER_FLAGS_INIT "${_lander_common} -nostartfiles --specs=nano.specs -Wl,--gc-sections")
set(CMAKE_EXECUTABLE_SUFFIX_C ".elf")
set(CMAKE_EXECUTABLE_SUFFIX_CXX ".elf")

# ctest runs each image under QEMU through this wrapper; it returns the image's semihosting exit code.
set(CMAKE_CROSSCOMPILING_EMULATOR "${CMAKE_CURRENT_LIST_DIR}/../firmware/target/qemu-run.sh;${LANDER_TARGET_BOARD}")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
