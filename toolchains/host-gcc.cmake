# Host build with Debian's gcc 12.
set(CMAKE_C_COMPILER gcc)
set(CMAKE_CXX_COMPILER g++)
