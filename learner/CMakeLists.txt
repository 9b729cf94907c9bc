# The learner (actor-critic training on the host), the policy blob writer, and the `lander` tool.

# build_commit(): the source tree's commit, looked up at every build (not only at configure time),
# rewritten only when it changes.
set(LANDER_BUILD_ID_CPP ${CMAKE_CURRENT_BINARY_DIR}/build_id.cpp)
add_custom_target(lander_build_id
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${LANDER_BUILD_ID_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/build_id.cmake
  BYPRODUCTS ${LANDER_BUILD_ID_CPP}
  VERBATIM)

add_library(lander_learn STATIC
  ${LANDER_BUILD_ID_CPP}
  src/build_info.cpp
  src/json_line.cpp
  src/coder.cpp
  src/golden.cpp
  src/flight.cpp
  src/actor_critic.cpp
  src/files.cpp
  src/trainer.cpp
  src/blob_writer.cpp
  src/experiment.cpp
  src/stats.cpp
  src/sweep.cpp
  src/report.cpp
  src/stop_signals.cpp
  src/rescue.cpp
  src/imitate.cpp
)
target_include_directories(lander_learn PUBLIC include)
add_dependencies(lander_learn lander_build_id)
# Its own object, so that a new commit recompiles only this file.
set_source_files_properties(${LANDER_BUILD_ID_CPP} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(lander_learn PUBLIC lander_flags lander_fw lander_sim PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(lander_learn PRIVATE LANDER_VERSION="${PROJECT_VERSION}")

add_executable(lander
  cli/main.cpp
  cli/cmd_sim.cpp
  cli/cmd_tiles.cpp
  cli/cmd_golden.cpp
  cli/cmd_train.cpp
  cli/cmd_bench.cpp
  cli/cmd_policy.cpp
  cli/cmd_baseline.cpp
  cli/cmd_sweep.cpp
)
target_link_libraries(lander PRIVATE lander_learn CLI11::CLI11)
target_compile_definitions(lander PRIVATE LANDER_VERSION="${PROJECT_VERSION}")

if(LANDER_UNITY_BUILD)
  # Two batches each, so that both cores of a small machine have one to compile.
  set_target_properties(lander_learn PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 7)
  set_target_properties(lander PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 5)
endif()
