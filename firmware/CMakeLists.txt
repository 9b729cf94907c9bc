# The allocation-free core: tile coder, trace queues, policy blob reader, frozen controller.
# Built with -fno-exceptions -fno-rtti; depends on nothing but heap-free standard headers.
add_library(lander_fw STATIC src/firmware.cpp src/blob.cpp)
target_include_directories(lander_fw PUBLIC include)
# Users get only what the controller's bit-exactness needs (lander_fw_flags); lander's warnings as
# errors and sanitizer compile flags stay on lander's own code. (A static library's private
# sanitizer link options still reach the executable, which needs their runtime: CMP0099.)
target_link_libraries(lander_fw PUBLIC lander_fw_flags PRIVATE lander_flags lander_embedded_flags)
