# The allocation-free core: tile coder, trace queues, policy blob reader, frozen controller.
# Built with -fno-exceptions -fno-rtti; depends on nothing but heap-free standard headers.
add_library(lander_fw STATIC src/firmware.cpp src/blob.cpp)
target_include_directories(lander_fw PUBLIC include)
target_link_libraries(lander_fw PUBLIC lander_flags PRIVATE lander_embedded_flags)
