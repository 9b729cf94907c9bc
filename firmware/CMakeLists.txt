# The allocation-free core: tile coder, trace queues, policy blob reader, frozen controller.
# Built with -fno-exceptions -fno-rtti; depends on nothing but heap-free standard headers.
if(NOT TARGET lander_fw_flags)
  message(FATAL_ERROR "lander/firmware cannot be added on its own: add lander's root directory, "
    "add_subdirectory(path/to/lander), which gives only the firmware to a project that adds it "
    "(LANDER_FIRMWARE_ONLY; docs/policy-blob.md, \"Embedding in firmware\")")
endif()
add_library(lander_fw STATIC src/firmware.cpp src/blob.cpp src/soft_double.cpp)
add_library(lander::fw ALIAS lander_fw)  # the name to link: a typo in it is a configure error
target_include_directories(lander_fw PUBLIC include)
# Users get only what the controller's bit-exactness needs (lander_fw_flags); lander's warnings as
# errors and sanitizer compile flags stay on lander's own code. (A static library's private
# sanitizer link options still reach the executable, which needs their runtime: CMP0099.)
target_link_libraries(lander_fw PUBLIC lander_fw_flags PRIVATE lander_flags lander_embedded_flags)
# On Arm, double + and - on a core without a double-precision FPU go through lander's correction of
# libgcc's soft-float addition (src/soft_double.cpp, lander/fw/soft_double.hpp); users' images too.
# __adddf3 and __subdf3 are libgcc's GNU names for the same routines, which only a direct call uses.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
  target_link_options(lander_fw INTERFACE
    LINKER:--wrap=__aeabi_dadd LINKER:--wrap=__aeabi_dsub LINKER:--wrap=__aeabi_drsub
    LINKER:--wrap=__adddf3 LINKER:--wrap=__subdf3)
endif()

# lander_embed_policy() and lander_embed_file(), for lander's targets and any project's.
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/lander_embed.cmake)
