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
# The same golden checks with the controller (a header template) compiled without optimisation.
# Every source it uses is compiled into it at -O0 (linking the optimised libraries would let the
# linker pick their copies of the inline firmware functions): all of the firmware and simulator,
# and of the learner the golden generators and what they call (a source missing here fails the
# link). The gcc and clang builds check -O0; the sanitizer builds run the optimised golden tests
# only (the -O0 copy of every library took 71 of the ASan build's 571 CPU-seconds).
if(NOT LANDER_SANITIZE AND NOT LANDER_TSAN)
  set(lander_O0_sources test_golden.cpp)
  foreach(lib lander_fw lander_sim)
    get_target_property(srcs ${lib} SOURCES)
    get_target_property(dir ${lib} SOURCE_DIR)
    foreach(src ${srcs})
      list(APPEND lander_O0_sources ${dir}/${src})
    endforeach()
  endforeach()
  foreach(src golden.cpp coder.cpp flight.cpp json_line.cpp)
    list(APPEND lander_O0_sources ${PROJECT_SOURCE_DIR}/learner/src/${src})
  endforeach()
  add_executable(test_golden_O0 ${lander_O0_sources})
  target_include_directories(test_golden_O0 PRIVATE ${PROJECT_SOURCE_DIR}/firmware/include
    ${PROJECT_SOURCE_DIR}/host_sim/include ${PROJECT_SOURCE_DIR}/learner/include)
  target_link_libraries(test_golden_O0 PRIVATE lander_catch_main Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
  target_compile_options(test_golden_O0 PRIVATE -O0)
  target_compile_definitions(test_golden_O0 PRIVATE LANDER_GOLDEN_DIR="${LANDER_GOLDEN_DIR}")
  catch_discover_tests(test_golden_O0 TEST_PREFIX "test_golden_O0: " PROPERTIES TIMEOUT 600)
endif()
lander_test(test_baseline test_baseline.cpp)
lander_test(test_learner test_learner.cpp)
lander_test(test_controller test_controller.cpp)
lander_test(test_math test_math.cpp)
lander_test(test_soft_double test_soft_double.cpp)
# The firmware headers refuse -ffast-math and its parts, and detect NaN and infinity by their bits
# under the flags that no macro shows (tests/unsafe_math). Host compilers only: the probe runs.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME firmware_unsafe_math COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER}
    -DCOMPILER_ID=${CMAKE_CXX_COMPILER_ID} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/unsafe_math -P ${CMAKE_CURRENT_SOURCE_DIR}/unsafe_math/check_unsafe_math.cmake)
  set_tests_properties(firmware_unsafe_math PROPERTIES TIMEOUT 300)
endif()
# The user docs' links, anchors and quoted repository paths (README.md, docs/).
lander_test(test_docs test_docs.cpp)
target_compile_definitions(test_docs PRIVATE LANDER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Heap checks replace the global allocator, so they get an executable of their own.
lander_test(test_no_heap test_no_heap.cpp)
if(LANDER_SANITIZE)
  target_compile_definitions(test_no_heap PRIVATE LANDER_NO_MALLOC_HOOK=1)
endif()
add_subdirectory(bench)
# Hostile input and crash safety (docs/reliability.md): the controller property test and the blob
# corruption matrices; `lander train` killed, resumed and starved of disk space.
lander_test(test_reliability test_reliability.cpp)
lander_test(test_crash_safety test_crash_safety.cpp)
target_compile_definitions(test_crash_safety PRIVATE LANDER_EXE="$<TARGET_FILE:lander>")
add_dependencies(test_crash_safety lander)
# fsync and write faults, injected by the executable's own definitions of those calls.
lander_test(test_io_faults test_io_faults.cpp)
# Fuzz targets: libFuzzer executables in the fuzz preset, seed-corpus replays everywhere else.
add_subdirectory(fuzz)
# Experiments, sweeps and reports (docs/reproducing-the-paper.md). The engine tests run the `lander`
# executable, GNU parallel and a private Slurm; a test that cannot run here prints "lander-test-skip:".
add_executable(test_sweep test_sweep.cpp)
target_link_libraries(test_sweep PRIVATE lander_catch_main lander_learn)
target_compile_definitions(test_sweep PRIVATE LANDER_EXE="$<TARGET_FILE:lander>"
  LANDER_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}" LANDER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_sweep lander)
catch_discover_tests(test_sweep TEST_PREFIX "test_sweep: " PROPERTIES TIMEOUT 600
  SKIP_REGULAR_EXPRESSION "lander-test-skip:")
# The `lander` command end to end: train → export → inspect → fly, JSON keys, bad input.
add_executable(test_cli test_cli.cpp)
target_link_libraries(test_cli PRIVATE lander_catch_main lander_learn nlohmann_json::nlohmann_json)
target_compile_definitions(test_cli PRIVATE LANDER_EXE="$<TARGET_FILE:lander>" LANDER_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                          LANDER_TEST_VERSION="${PROJECT_VERSION}" LANDER_CXX="${CMAKE_CXX_COMPILER}")
add_dependencies(test_cli lander)
catch_discover_tests(test_cli TEST_PREFIX "test_cli: " PROPERTIES TIMEOUT 300)
# A firmware project's own CMake build that adds lander (tests/consumer, docs/policy-blob.md): in a
# fresh directory with this build's compiler, nothing downloaded; it embeds the committed policy
# and must give `lander record`'s commands bit for bit, with its own warning flags and lander_fw's
# -ffp-contract=off. consumer_cortex_m7 cross-builds it with a project's own Cortex-M7 toolchain.
set(lander_consumer_args -DLANDER_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DLANDER_EXE=$<TARGET_FILE:lander>
  -DGENERATOR=${CMAKE_GENERATOR} -DMAKE_PROGRAM=${CMAKE_MAKE_PROGRAM})
add_test(NAME consumer_project COMMAND ${CMAKE_COMMAND} ${lander_consumer_args}
  -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer -DC_COMPILER=${CMAKE_C_COMPILER} -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
add_test(NAME consumer_cortex_m7 COMMAND ${CMAKE_COMMAND} ${lander_consumer_args}
  -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer-cortex-m7
  -DTOOLCHAIN=${CMAKE_CURRENT_SOURCE_DIR}/consumer/toolchain-cortex-m7.cmake
  -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
set_tests_properties(consumer_project consumer_cortex_m7 PROPERTIES TIMEOUT 300
  SKIP_REGULAR_EXPRESSION "lander-test-skip:")
