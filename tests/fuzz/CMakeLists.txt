# Fuzz targets (docs/reliability.md). In a clang build with LANDER_FUZZ=ON (preset `fuzz`) each is a
# libFuzzer executable, run for a bounded time by run-fuzzers.sh; in every other build each is linked
# with a replay main instead, and ctest replays its seed corpus, so the targets compile with both
# compilers and the corpus stays valid (under ASan+UBSan in the asan preset).
set(LANDER_FUZZ_CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
set(lander_fuzz_names blob checkpoint config episodes experiment observation)

# Regenerates the committed seeds: make_fuzz_corpus tests/fuzz/corpus
add_executable(make_fuzz_corpus make_fuzz_corpus.cpp)
target_link_libraries(make_fuzz_corpus PRIVATE lander_learn)

add_custom_target(lander_fuzzers)
set(lander_fuzz_list "")
foreach(name ${lander_fuzz_names})
  set(corpus ${LANDER_FUZZ_CORPUS}/${name})
  set(dict ${CMAKE_CURRENT_SOURCE_DIR}/${name}.dict)
  if(NOT EXISTS ${dict})
    set(dict "")
  endif()
  if(LANDER_FUZZ_ENABLED)
    set(exe fuzz_${name})
    add_executable(${exe} fuzz_${name}.cpp)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
    add_dependencies(lander_fuzzers ${exe})
    # One line per fuzzer for run-fuzzers.sh: name|executable|seed corpus|dictionary
    string(APPEND lander_fuzz_list "${exe}|$<TARGET_FILE:${exe}>|${corpus}|${dict}\n")
    set(replay ${exe} -runs=0 ${corpus})
  else()
    set(exe fuzz_${name}_replay)
    add_executable(${exe} fuzz_${name}.cpp replay_main.cpp)
    set(replay ${exe} ${corpus})
  endif()
  target_link_libraries(${exe} PRIVATE lander_learn)
  if(BUILD_TESTING)
    add_test(NAME fuzz_${name}_seed_corpus COMMAND ${replay})
    set_tests_properties(fuzz_${name}_seed_corpus PROPERTIES TIMEOUT 120)
  endif()
endforeach()
if(LANDER_FUZZ_ENABLED)
  file(GENERATE OUTPUT ${CMAKE_BINARY_DIR}/fuzzers.txt CONTENT "${lander_fuzz_list}")
endif()
if(BUILD_TESTING)
  add_test(NAME fuzz_seed_corpus_is_current COMMAND make_fuzz_corpus --check ${LANDER_FUZZ_CORPUS})
endif()
