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
