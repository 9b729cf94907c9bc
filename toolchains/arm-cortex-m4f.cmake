# Cortex-M4F: single-precision FPU only (FPv4-SP-D16), hard-float ABI; doubles run in libgcc's
# software routines. Runs on QEMU's mps2-an386.
set(LANDER_TARGET_CPU cortex-m4f)
set(LANDER_TARGET_CPU_FLAGS "-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
set(LANDER_TARGET_BOARD mps2-an386)
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-common.cmake)
