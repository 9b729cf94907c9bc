# A firmware project's own build using lander the documented way (docs/policy-blob.md, "Embedding
# in firmware"): lander added as a subdirectory, the controller library linked, a policy blob and a
# data file embedded into this project's own target. Its code is built with its own flags, not
# lander's. The host test consumer_project (tests/CMakeLists.txt) configures, builds and runs it;
# consumer_cortex_m7 cross-builds it with toolchain-cortex-m7.cmake.
cmake_minimum_required(VERSION 3.25)
project(lander_consumer LANGUAGES C CXX ASM)

# In a real project lander is a git submodule inside the tree: add_subdirectory(third_party/lander).
# Here it is this repository, outside the consumer's source tree, hence the binary directory.
get_filename_component(lander_root "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
set(LANDER_DIR "${lander_root}" CACHE PATH "lander's source tree")
add_subdirectory(${LANDER_DIR} lander)

set(CONSUMER_POLICY "${LANDER_DIR}/tests/golden/policy_h15.llpb" CACHE FILEPATH "The policy blob flown")
set(CONSUMER_STREAM "" CACHE FILEPATH "`lander record` of that policy: observations and the host's commands")
if(NOT EXISTS "${CONSUMER_STREAM}")
  message(FATAL_ERROR "CONSUMER_STREAM: give a `lander record` stream of ${CONSUMER_POLICY}")
endif()

if(CMAKE_CROSSCOMPILING)
  # The board's startup code and linker script are the firmware project's own: a library here.
  add_library(consumer STATIC controller.cpp)
else()
  add_executable(consumer main.cpp controller.cpp)
endif()
# This project's own warning policy: reported, not errors (lander's -Werror must not reach it).
target_compile_options(consumer PRIVATE -Wall -Wextra -Wpedantic)
target_link_libraries(consumer PRIVATE lander::fw)
# OUTPUT: controller.cpp #includes the generated source, so that its static_assert checks the
# policy against the controller's configuration type at compile time.
lander_embed_policy(TARGET consumer BLOB ${CONSUMER_POLICY} NAMESPACE consumer_policy OUTPUT policy_source)
target_compile_definitions(consumer PRIVATE CONSUMER_POLICY_SOURCE="${policy_source}")
lander_embed_file(TARGET consumer FILE ${CONSUMER_STREAM} SYMBOL consumer_stream)
