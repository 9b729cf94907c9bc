find_package(Catch2 2 REQUIRED)
include(Catch)

add_library(lander_catch_main OBJECT catch_main.cpp)
target_link_libraries(lander_catch_main PUBLIC Catch2::Catch2 lander_flags)

set(LANDER_GOLDEN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/golden)

# lander_test(NAME SOURCES...): a Catch2 executable whose test cases ctest discovers one by one.
function(lander_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE lander_catch_main lander_learn)
  target_compile_definitions(${name} PRIVATE LANDER_GOLDEN_DIR="${LANDER_GOLDEN_DIR}"
    LANDER_BINARY_DIR="${CMAKE_BINARY_DIR}")
  catch_discover_tests(${name} TEST_PREFIX "${name}: " PROPERTIES TIMEOUT 600)
endfunction()

lander_test(test_sim test_sim.cpp)
lander_test(test_episode test_episode.cpp)
lander_test(test_tile_coder test_tile_coder.cpp)
lander_test(test_golden test_golden.cpp)

# Heap checks replace the global allocator, so they get an executable of their own.
lander_test(test_no_heap test_no_heap.cpp)
if(LANDER_SANITIZE)
  target_compile_definitions(test_no_heap PRIVATE LANDER_NO_MALLOC_HOOK=1)
endif()
