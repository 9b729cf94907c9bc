# The firmware headers refuse the unsafe-math flags whose macros show them (-ffast-math and its
# parts), and stay correct under the ones that define none (clang's -fno-honor-nans alone). Run as
#   cmake -DCXX=... -DCOMPILER_ID=GNU|Clang -DSOURCE_DIR=... -DWORK_DIR=... -P check_unsafe_math.cmake
file(MAKE_DIRECTORY ${WORK_DIR})
set(includes -I${SOURCE_DIR}/firmware/include)
set(probe ${SOURCE_DIR}/tests/unsafe_math/nan_observation.cpp)

function(compile result_var out_var)
  execute_process(COMMAND ${CXX} -std=c++20 -O2 -ffp-contract=off ${includes} ${ARGN}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  set(${result_var} ${rc} PARENT_SCOPE)
  set(${out_var} "${out}${err}" PARENT_SCOPE)
endfunction()

# Without any such flag the probe compiles (so the refusals below are the flags' doing).
compile(rc out -fsyntax-only ${probe})
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the probe does not compile without unsafe-math flags:\n${out}")
endif()

set(refused -ffast-math -ffinite-math-only)
if(COMPILER_ID STREQUAL "GNU")
  list(APPEND refused -fassociative-math -freciprocal-math -fno-signed-zeros)  # gcc names each one
endif()
foreach(flag ${refused})
  # -fassociative-math needs signed zeros and traps off to take effect in gcc.
  set(extra)
  if(flag STREQUAL "-fassociative-math")
    set(extra -fno-signed-zeros -fno-trapping-math)
  endif()
  compile(rc out -fsyntax-only ${flag} ${extra} ${probe})
  if(rc EQUAL 0 OR NOT out MATCHES "must be compiled without -ffast-math")
    message(FATAL_ERROR "the firmware headers accept ${flag} (exit ${rc}):\n${out}")
  endif()
  message(STATUS "refused: ${flag}")
endforeach()

if(COMPILER_ID STREQUAL "Clang")
  compile(rc out -fno-honor-nans ${probe} -o ${WORK_DIR}/nan_observation)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "the probe does not compile with -fno-honor-nans:\n${out}")
  endif()
  execute_process(COMMAND ${WORK_DIR}/nan_observation RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "under -fno-honor-nans: ${out}${err}")
  endif()
  message(STATUS "-fno-honor-nans: ${out}")
endif()

# Contraction defines no macro: the controller's load() tests the arithmetic itself and refuses a
# build that fuses a * b + c (BlobError::fused_multiply_add). Only a CPU with an FMA unit can show it.
set(cpuinfo "")
if(EXISTS /proc/cpuinfo)
  file(READ /proc/cpuinfo cpuinfo)
endif()
if(NOT cpuinfo MATCHES "flags[^\n]* fma( |\n)")
  message(STATUS "contraction: skipped, this CPU has no fused multiply-add")
  return()
endif()
set(contraction_probe ${SOURCE_DIR}/tests/unsafe_math/contraction.cpp ${SOURCE_DIR}/firmware/src/blob.cpp)
set(blob ${SOURCE_DIR}/tests/golden/policy_h15.llpb)
# NAME|EXPECTED exit (0 loaded, 2 refused)|FLAGS, comma-separated (the standard and -O2 included).
set(cases "off|0|-std=c++20,-O2,-mfma,-ffp-contract=off" "fast|2|-std=c++20,-O2,-mfma,-ffp-contract=fast")
if(COMPILER_ID STREQUAL "GNU")
  list(APPEND cases "gnu_default|2|-std=gnu++20,-O2,-mfma")  # gcc's GNU dialects contract by default
else()
  list(APPEND cases "on|2|-std=c++20,-O2,-mfma,-ffp-contract=on" "clang_default|2|-std=c++20,-O2,-mfma")
endif()
foreach(case IN LISTS cases)
  string(REPLACE "|" ";" fields "${case}")
  list(GET fields 0 name)
  list(GET fields 1 expected)
  list(GET fields 2 flags)
  string(REPLACE "," ";" flags "${flags}")
  execute_process(COMMAND ${CXX} ${flags} ${includes} ${contraction_probe} -o ${WORK_DIR}/contraction_${name}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "the contraction probe does not compile with ${flags}:\n${out}${err}")
  endif()
  execute_process(COMMAND ${WORK_DIR}/contraction_${name} ${blob} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL expected)
    message(FATAL_ERROR "contraction ${name} (${flags}): exit ${rc}, expected ${expected}:\n${out}${err}")
  endif()
  string(STRIP "${out}" out)
  message(STATUS "contraction ${name}: ${out}")
endforeach()
