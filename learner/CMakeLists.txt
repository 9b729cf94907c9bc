# The learner (actor-critic training on the host), the policy blob writer, and the `lander` tool.
add_library(lander_learn STATIC
  src/json_line.cpp
  src/coder.cpp
  src/golden.cpp
)
target_include_directories(lander_learn PUBLIC include)
target_link_libraries(lander_learn PUBLIC lander_flags lander_fw lander_sim)

find_package(CLI11 REQUIRED)
add_executable(lander
  cli/main.cpp
  cli/cmd_sim.cpp
  cli/cmd_tiles.cpp
  cli/cmd_golden.cpp
)
target_link_libraries(lander PRIVATE lander_learn CLI11::CLI11)
target_compile_definitions(lander PRIVATE LANDER_VERSION="${PROJECT_VERSION}")
