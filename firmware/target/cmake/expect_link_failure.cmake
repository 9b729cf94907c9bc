# Builds a probe image that uses the heap or exceptions and passes only if its link fails on the
# guard (an undefined __wrap_<symbol>), i.e. the guard really stops such code.
#   cmake -DBUILD_DIR=... -DTARGET=probe -DEXPECT=regex -P expect_link_failure.cmake
execute_process(COMMAND "${CMAKE_COMMAND}" --build "${BUILD_DIR}" --target "${TARGET}"
  OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc)
if(rc EQUAL 0)
  message(FATAL_ERROR "${TARGET} linked, but it uses the heap or exceptions: the guard does not work")
endif()
if(NOT "${out}${err}" MATCHES "${EXPECT}")
  message(FATAL_ERROR "${TARGET} failed to build, but not on the guard (expected /${EXPECT}/):\n${out}${err}")
endif()
string(REGEX MATCH "undefined reference to `__wrap_[^']*'" first "${out}${err}")
message("${TARGET}: link refused as expected (${first})")
