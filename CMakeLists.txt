cmake_minimum_required(VERSION 3.25)
project(lander VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(LANDER_FUZZ "Build the libFuzzer targets (clang only)" OFF)
option(LANDER_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(LANDER_TSAN "Build with ThreadSanitizer (the Hogwild workers' shared table)" OFF)
# The host tool and learner compile as two unity batches each: their sources share the heavy
# header-only CLI11 and nlohmann_json, whose inline functions otherwise compile once per source
# (README.md, "The test suite"). OFF gives one object per source, for editing one of them; the
# clang preset builds that way, so that the suite still compiles every source with only its own includes.
option(LANDER_UNITY_BUILD "Compile the learner library and the lander tool as unity batches" ON)

# Another project can add lander with add_subdirectory() (docs/policy-blob.md, "Embedding in
# firmware"). It then gets only the firmware: lander_fw and lander_embed_policy()/lander_embed_file(),
# no host tools, tests or their packages, unless it sets LANDER_FIRMWARE_ONLY to OFF.
if(PROJECT_IS_TOP_LEVEL)
  set(lander_firmware_only_default OFF)
else()
  set(lander_firmware_only_default ON)
endif()
option(LANDER_FIRMWARE_ONLY "Only the firmware library lander_fw and the embedding functions (no host tools, no tests)"
  ${lander_firmware_only_default})

# What every translation unit that includes the firmware headers needs, lander's own and those of a
# project linking lander_fw: C++20, and no floating-point contraction, so that host (gcc, clang) and
# Cortex-M commands agree bit for bit. Nothing else of lander's flags reaches such a project.
add_library(lander_fw_flags INTERFACE)
target_compile_features(lander_fw_flags INTERFACE cxx_std_20)
target_compile_options(lander_fw_flags INTERFACE -ffp-contract=off)

# Warnings are errors in lander's own builds. In a project that adds lander they are reported but
# do not stop its build: another compiler release may warn where this one does not.
option(LANDER_WARNINGS_AS_ERRORS "Compile lander's own sources with -Werror" ${PROJECT_IS_TOP_LEVEL})

# Flags of lander's own targets, never passed on to a project linking lander_fw: warnings (as errors,
# above), no floating-point contraction (as above), no errno from math functions.
add_library(lander_flags INTERFACE)
target_compile_options(lander_flags INTERFACE
  -Wall -Wextra -Wpedantic -ffp-contract=off -fno-math-errno)
if(LANDER_WARNINGS_AS_ERRORS)
  target_compile_options(lander_flags INTERFACE -Werror)
endif()
# GCC 12 reports false -Wrestrict overlaps inside std::string's operator+ at -O2/-O3 (GCC bugs
# 105329 and 105651, fixed in GCC 13); the warning stays on everywhere else.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(lander_flags INTERFACE $<$<COMPILE_LANGUAGE:CXX>:-Wno-restrict>)
endif()
if(LANDER_SANITIZE)
  target_compile_options(lander_flags INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer)
  target_link_options(lander_flags INTERFACE -fsanitize=address,undefined)
endif()
if(LANDER_TSAN)
  target_compile_options(lander_flags INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(lander_flags INTERFACE -fsanitize=thread)
endif()
# libFuzzer builds (preset fuzz, tests/fuzz): every target gets coverage instrumentation and
# ASan+UBSan, so the fuzzers see into the libraries; only the fuzz executables link libFuzzer.
set(LANDER_FUZZ_ENABLED OFF)
if(LANDER_FUZZ)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    set(LANDER_FUZZ_ENABLED ON)
    target_compile_options(lander_flags INTERFACE -fsanitize=fuzzer-no-link,address,undefined
      -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(lander_flags INTERFACE -fsanitize=address,undefined)
  else()
    message(WARNING "LANDER_FUZZ needs clang (toolchains/host-clang.cmake): no fuzz targets are built")
  endif()
endif()

# Flags of code that runs on the target: no exceptions, no RTTI.
add_library(lander_embedded_flags INTERFACE)
target_compile_options(lander_embedded_flags INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)

add_subdirectory(firmware)

if(CMAKE_CROSSCOMPILING)
  # Cross build for a Cortex-M: only the firmware, and in lander's own cross presets its
  # processor-in-the-loop images (they need lander's toolchain files and board linker scripts).
  if(PROJECT_IS_TOP_LEVEL AND NOT LANDER_FIRMWARE_ONLY)
    enable_testing()
    add_subdirectory(firmware/target)
  endif()
  return()
endif()
if(LANDER_FIRMWARE_ONLY)
  return()
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
add_subdirectory(host_sim)
add_subdirectory(learner)

if(NOT PROJECT_IS_TOP_LEVEL)
  return()  # a project that adds lander with its host tools gets the `lander` command, not lander's tests
endif()
include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
elseif(LANDER_FUZZ_ENABLED)
  add_subdirectory(tests/fuzz)  # the fuzz preset builds the fuzzers alone
endif()
