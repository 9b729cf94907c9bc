# Cortex-M7 with the double-precision FPU (FPv5-D16), hard-float ABI; runs on QEMU's mps2-an500.
set(LANDER_TARGET_CPU cortex-m7)
set(LANDER_TARGET_CPU_FLAGS "-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard")
set(LANDER_TARGET_BOARD mps2-an500)
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-common.cmake)
