# Runs an image under the emulator and checks its exit code and output (for images that must fail).
#   cmake -DRUNNER=qemu-run.sh -DBOARD=mps2-an500 -DIMAGE=x.elf -DEXPECT_CODE=3 -DEXPECT_REGEX=... -P expect_run.cmake
execute_process(COMMAND "${RUNNER}" "${BOARD}" "${IMAGE}" OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc)
message("${out}${err}")
if(NOT rc STREQUAL "${EXPECT_CODE}")
  message(FATAL_ERROR "exit status ${rc}, expected ${EXPECT_CODE}")
endif()
if(NOT "${out}${err}" MATCHES "${EXPECT_REGEX}")
  message(FATAL_ERROR "output does not match /${EXPECT_REGEX}/")
endif()
