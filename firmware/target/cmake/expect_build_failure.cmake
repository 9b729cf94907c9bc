# Builds a probe target that must NOT build, and passes only if the build fails with the expected
# message: the heap/exception link guard, or a policy compiled for another configuration.
#   cmake -DBUILD_DIR=... -DTARGET=probe -DEXPECT=regex -P expect_build_failure.cmake
execute_process(COMMAND "${CMAKE_COMMAND}" --build "${BUILD_DIR}" --target "${TARGET}"
  OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc)
if(rc EQUAL 0)
  message(FATAL_ERROR "${TARGET} built, but it must not: the check it probes does not work")
endif()
if(NOT "${out}${err}" MATCHES "${EXPECT}")
  message(FATAL_ERROR "${TARGET} failed to build, but not for the expected reason (/${EXPECT}/):\n${out}${err}")
endif()
string(REGEX MATCH "${EXPECT}[^\n]*" first "${out}${err}")
message("${TARGET}: refused as expected (${first})")
