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
# The firmware's own sources (firmware.cpp includes every header) are held to what embedded teams
# commonly require beyond -Wall -Wextra: no implicit narrowing or sign change, no shadowing, and no
# float silently promoted to double (a software routine on the Cortex-M4F).
target_compile_options(lander_fw PRIVATE -Wconversion -Wsign-conversion -Wshadow -Wdouble-promotion)
# On Arm, every double operation on a core without a double-precision FPU goes through lander's
# straight-line, correctly rounded helpers (src/soft_double.cpp, lander/fw/soft_double.hpp) in
# place of libgcc's, and so do the C library's floor and sqrt; users' images too. The GNU names are
# libgcc's aliases of the same routines, which only direct calls use.
set(LANDER_FW_SOFT_DOUBLE_HELPERS
  __aeabi_dadd __aeabi_dsub __aeabi_drsub __aeabi_dmul __aeabi_ddiv
  __aeabi_i2d __aeabi_ui2d __aeabi_l2d __aeabi_ul2d __aeabi_f2d __aeabi_d2f
  __aeabi_d2iz __aeabi_d2uiz __aeabi_d2lz __aeabi_d2ulz
  __aeabi_dcmpeq __aeabi_dcmplt __aeabi_dcmple __aeabi_dcmpge __aeabi_dcmpgt __aeabi_dcmpun
  __aeabi_cdcmple __aeabi_cdcmpeq __aeabi_cdrcmple
  __adddf3 __subdf3 __muldf3 __divdf3 __floatsidf __floatunsidf __floatdidf __floatundidf
  __extendsfdf2 __truncdfsf2 __fixdfsi __fixunsdfsi __fixdfdi __fixunsdfdi
  __cmpdf2 __eqdf2 __nedf2 __ltdf2 __ledf2 __gtdf2 __gedf2 __unorddf2
  floor sqrt)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
  list(TRANSFORM LANDER_FW_SOFT_DOUBLE_HELPERS PREPEND "LINKER:--wrap=" OUTPUT_VARIABLE lander_fw_wraps)
  target_link_options(lander_fw INTERFACE ${lander_fw_wraps})
endif()

# lander_embed_policy() and lander_embed_file(), for lander's targets and any project's.
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/lander_embed.cmake)
