# The 2-D rigid-body Apollo LM simulator and the episode around it (SPEC 1-2).
add_library(lander_sim STATIC src/lander.cpp src/episode.cpp src/drop.cpp src/baseline.cpp src/host_math.cpp)
target_include_directories(lander_sim PUBLIC include)
target_link_libraries(lander_sim PUBLIC lander_flags lander_fw Eigen3::Eigen)
