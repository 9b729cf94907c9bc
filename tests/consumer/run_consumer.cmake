# The ctest tests consumer_project and consumer_cortex_m7: configures and builds tests/consumer (a
# firmware project's own build that adds lander, docs/policy-blob.md) in a fresh directory, with
# the given compilers or toolchain file and the host `lander` as LANDER_HOST_LANDER; checks the
# compile commands (lander_fw gives the project's code -ffp-contract=off and none of lander's own
# flags, while lander's code keeps its warnings, not as errors) and the project's own warnings; on the host, runs it:
# every command of `lander record`'s stream again, bit for bit.
#   cmake -DLANDER_SOURCE_DIR=... -DLANDER_EXE=... -DWORK_DIR=... -DGENERATOR=... [-DMAKE_PROGRAM=...]
#         (-DC_COMPILER=... -DCXX_COMPILER=... | -DTOOLCHAIN=file) -P run_consumer.cmake
cmake_minimum_required(VERSION 3.25)

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}${err}")
  endif()
  set(run_output "${out}${err}" PARENT_SCOPE)
endfunction()

set(consumer_dir "${LANDER_SOURCE_DIR}/tests/consumer")
set(build "${WORK_DIR}/build")
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

set(args -G "${GENERATOR}" -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON
  "-DLANDER_DIR=${LANDER_SOURCE_DIR}" "-DLANDER_HOST_LANDER=${LANDER_EXE}"
  "-DCONSUMER_STREAM=${WORK_DIR}/stream.llos")
if(MAKE_PROGRAM)
  list(APPEND args "-DCMAKE_MAKE_PROGRAM=${MAKE_PROGRAM}")
endif()
if(TOOLCHAIN)
  find_program(arm_cxx arm-none-eabi-g++)
  if(NOT arm_cxx)
    message("lander-test-skip: no arm-none-eabi-g++ (toolchains/ensure-packages.sh, LANDER_TARGET_PACKAGES)")
    return()
  endif()
  # Its CPU flags are CMAKE_CXX_FLAGS_INIT, so CMAKE_CXX_FLAGS must stay unset here.
  list(APPEND args "-DCMAKE_TOOLCHAIN_FILE=${TOOLCHAIN}")
else()
  list(APPEND args "-DCMAKE_C_COMPILER=${C_COMPILER}" "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}")
  # On an x86-64 with FMA, let the compiler use it: gcc and clang then contract a * b + c into a
  # fused multiply-add unless -ffp-contract=off reaches the code, and the commands would differ.
  file(READ /proc/cpuinfo cpuinfo LIMIT 8192)
  if(cpuinfo MATCHES "flags[^\n]* fma( |\n)")
    list(APPEND args -DCMAKE_CXX_FLAGS=-mfma)
  endif()
endif()

# The commands the host tool gives: 5 episodes in the loop, then clipped, wrapped, non-finite inputs.
run("lander record" "${LANDER_EXE}" record "${LANDER_SOURCE_DIR}/tests/golden/policy_h15.llpb"
  --episodes 5 --seed 7 --out "${WORK_DIR}/stream.llos")
run("configuring tests/consumer" "${CMAKE_COMMAND}" -S "${consumer_dir}" -B "${build}" ${args})
run("building tests/consumer" "${CMAKE_COMMAND}" --build "${build}" --parallel 2)
set(build_log "${run_output}")

# The project's code: its own flags plus lander_fw's -ffp-contract=off; none of lander's own.
file(READ "${build}/compile_commands.json" commands)
string(JSON n LENGTH "${commands}")
math(EXPR last "${n} - 1")
set(seen "")
foreach(i RANGE ${last})
  string(JSON file GET "${commands}" ${i} file)
  string(JSON command GET "${commands}" ${i} command)
  get_filename_component(name "${file}" NAME)
  string(FIND "${file}" "${consumer_dir}/" in_consumer)
  if(in_consumer EQUAL 0 AND name MATCHES "\\.cpp$")
    list(APPEND seen ${name})
    if(NOT command MATCHES " -ffp-contract=off( |$)")
      message(FATAL_ERROR "${name} is compiled without -ffp-contract=off, which lander_fw must give it:\n${command}")
    endif()
    foreach(flag -Werror -fno-math-errno -fsanitize -Wno-restrict)
      if(command MATCHES " ${flag}")
        message(FATAL_ERROR "${name} is compiled with lander's own ${flag}:\n${command}")
      endif()
    endforeach()
  elseif(file MATCHES "/firmware/src/blob\\.cpp$")
    list(APPEND seen lander:blob.cpp)
    # lander's warnings stay on for its own code, but as a subproject they do not stop the build
    # (LANDER_WARNINGS_AS_ERRORS is OFF unless lander is the top-level project).
    if(NOT command MATCHES " -Wall " OR command MATCHES " -Werror( |$)")
      message(FATAL_ERROR "lander's own firmware/src/blob.cpp should have -Wall and no -Werror here:\n${command}")
    endif()
  endif()
endforeach()
list(SORT seen)
message("compile commands checked: ${seen}")
if(NOT "controller.cpp" IN_LIST seen OR NOT "lander:blob.cpp" IN_LIST seen)
  message(FATAL_ERROR "compile_commands.json lacks controller.cpp or lander's blob.cpp:\n${commands}")
endif()
# The warning the project's flags ask for appears, and does not stop the build.
if(NOT build_log MATCHES "controller\\.cpp:[0-9:]+ warning: unused parameter")
  message(FATAL_ERROR "no unused-parameter warning from controller.cpp in the build:\n${build_log}")
endif()
if(build_log MATCHES "executable stack")
  message(FATAL_ERROR "lander_embed_file's object makes the stack executable:\n${build_log}")
endif()
if(IS_DIRECTORY "${build}/lander/learner")
  message(FATAL_ERROR "the consumer's build configured lander's host tools (LANDER_FIRMWARE_ONLY should be ON)")
endif()

if(TOOLCHAIN)
  # The Cortex-M7's FPU has fused multiply-adds, and gcc contracts a * b + c into them unless
  # -ffp-contract=off reached the code (it does, 323 times, in controller.cpp without it).
  find_program(arm_objdump arm-none-eabi-objdump REQUIRED)
  run("arm-none-eabi-objdump" "${arm_objdump}" -d "${build}/libconsumer.a")
  string(REGEX MATCHALL "\tvfn?m[as]\\.f[0-9]+" fused "${run_output}")
  list(LENGTH fused fused_count)
  if(NOT run_output MATCHES "<_ZN8consumer15controller_step" OR NOT fused_count EQUAL 0)
    message(FATAL_ERROR "libconsumer.a: no controller_step, or ${fused_count} fused multiply-adds")
  endif()
  message("libconsumer.a (Cortex-M7): controller_step, no fused multiply-add")
  return()
endif()
run("running the consumer" "${build}/consumer")
message("${run_output}")
if(NOT run_output MATCHES "\"mismatches\":0}")
  message(FATAL_ERROR "unexpected output of the consumer")
endif()
