# Host build with Debian's clang 14 (and its libstdc++: the same results as gcc are expected).
set(CMAKE_C_COMPILER clang-14)
set(CMAKE_CXX_COMPILER clang++-14)
