# The allocation-free core: tile coder, trace queues, policy blob reader, frozen controller.
# Built with -fno-exceptions -fno-rtti; depends on nothing but heap-free standard headers.
add_library(lander_fw STATIC src/firmware.cpp src/blob.cpp src/soft_double.cpp)
target_include_directories(lander_fw PUBLIC include)
target_link_libraries(lander_fw PUBLIC lander_flags PRIVATE lander_embedded_flags)
# On Arm, double + and - on a core without a double-precision FPU go through lander's correction of
# libgcc's soft-float addition (src/soft_double.cpp, lander/fw/soft_double.hpp).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
  target_link_options(lander_fw INTERFACE
    LINKER:--wrap=__aeabi_dadd LINKER:--wrap=__aeabi_dsub LINKER:--wrap=__aeabi_drsub)
endif()
