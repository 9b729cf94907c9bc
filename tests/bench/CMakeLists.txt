# Google Benchmark micro-benchmarks (Debian's libbenchmark-dev). Not a ctest test: timings belong to
# benchmarks; ctest only checks that the binary runs (a few iterations each).
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(STATUS "libbenchmark-dev not found: lander_benchmarks is not built")
  return()
endif()
add_executable(lander_benchmarks bench_main.cpp)
target_link_libraries(lander_benchmarks PRIVATE lander_learn benchmark::benchmark)
add_test(NAME lander_benchmarks_run COMMAND lander_benchmarks --benchmark_min_time=0.001)
