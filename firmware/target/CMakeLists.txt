# Processor-in-the-loop images for the Cortex-M cross builds (presets cortex-m7 and cortex-m4f):
# each image is a bare-metal ELF that ctest runs under QEMU (CMAKE_CROSSCOMPILING_EMULATOR, set by
# the toolchain file), passing when the image exits 0 through semihosting.
if(NOT LANDER_TARGET_BOARD OR NOT LANDER_TARGET_CPU)
  message(FATAL_ERROR "firmware/target needs a Cortex-M toolchain file (toolchains/arm-cortex-*.cmake)")
endif()

set(LANDER_TARGET_LD_DIR ${CMAKE_CURRENT_SOURCE_DIR}/ld)
set(LANDER_LINKER_SCRIPT ${LANDER_TARGET_LD_DIR}/${LANDER_TARGET_BOARD}.ld)
if(NOT EXISTS ${LANDER_LINKER_SCRIPT})
  message(FATAL_ERROR "no linker script for board ${LANDER_TARGET_BOARD}: ${LANDER_LINKER_SCRIPT}")
endif()

# Startup, semihosting and timer: an object library, so the vector table and the reset handler are
# always linked (nothing references them by name).
add_library(lander_target_rt OBJECT startup.cpp runtime.cpp timing.cpp)
target_include_directories(lander_target_rt PUBLIC include)
target_link_libraries(lander_target_rt PUBLIC lander_flags lander_embedded_flags)

# Heap and exception guard: every reference to these symbols is redirected to __wrap_<symbol>,
# which nothing defines, so an image that would allocate or throw fails to link. (newlib's own
# stdio and string helpers call the reentrant _malloc_r, hence those too.) The symbol scan test
# below checks the final ELF as well.
set(LANDER_GUARDED_SYMBOLS
  malloc free calloc realloc memalign aligned_alloc posix_memalign valloc pvalloc
  _malloc_r _free_r _calloc_r _realloc_r _memalign_r _sbrk _sbrk_r
  # operator new / new[] / delete / delete[] (size_t is unsigned int here), with their size,
  # alignment and nothrow forms
  _Znwj _Znaj _ZnwjRKSt9nothrow_t _ZnajRKSt9nothrow_t
  _ZnwjSt11align_val_t _ZnajSt11align_val_t _ZnwjSt11align_val_tRKSt9nothrow_t _ZnajSt11align_val_tRKSt9nothrow_t
  _ZdlPv _ZdaPv _ZdlPvj _ZdaPvj _ZdlPvRKSt9nothrow_t _ZdaPvRKSt9nothrow_t
  _ZdlPvSt11align_val_t _ZdaPvSt11align_val_t _ZdlPvjSt11align_val_t _ZdaPvjSt11align_val_t
  # the C++ exception runtime
  __cxa_allocate_exception __cxa_free_exception __cxa_throw __cxa_rethrow
  __cxa_begin_catch __cxa_end_catch __cxa_bad_cast __cxa_bad_typeid __cxa_throw_bad_array_new_length
  __gxx_personality_v0 _Unwind_Resume _Unwind_RaiseException
  # libstdc++'s throw helpers, which the library's headers call even under -fno-exceptions (the
  # nano libstdc++ turns them into abort(); the full one into __cxa_throw)
  _ZSt16__throw_bad_castv _ZSt17__throw_bad_allocv _ZSt18__throw_bad_typeidv _ZSt19__throw_ios_failurePKc
  _ZSt19__throw_ios_failurePKci _ZSt19__throw_logic_errorPKc _ZSt19__throw_range_errorPKc
  _ZSt19__throw_regex_errorNSt15regex_constants10error_typeE _ZSt20__throw_domain_errorPKc
  _ZSt20__throw_future_errori _ZSt20__throw_length_errorPKc _ZSt20__throw_out_of_rangePKc
  _ZSt20__throw_system_errori _ZSt21__throw_bad_exceptionv _ZSt21__throw_runtime_errorPKc
  _ZSt22__throw_overflow_errorPKc _ZSt23__throw_underflow_errorPKc _ZSt24__throw_invalid_argumentPKc
  _ZSt24__throw_out_of_range_fmtPKcz _ZSt25__throw_bad_function_callv _ZSt28__throw_bad_array_new_lengthv
  _ZN9__gnu_cxx26__throw_insufficient_spaceEPKcS1_)
list(TRANSFORM LANDER_GUARDED_SYMBOLS PREPEND "LINKER:--wrap=" OUTPUT_VARIABLE LANDER_GUARD_OPTIONS)

# lander_target_image(NAME SOURCES...): a bare-metal image for this board, with a linker map.
function(lander_target_image name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE lander_target_rt lander_fw lander_flags lander_embedded_flags)
  target_compile_definitions(${name} PRIVATE LANDER_TARGET_CPU="${LANDER_TARGET_CPU}"
    LANDER_TARGET_BOARD="${LANDER_TARGET_BOARD}" LANDER_TARGET_IMAGE="${name}")
  target_link_options(${name} PRIVATE -T${LANDER_LINKER_SCRIPT} -L${LANDER_TARGET_LD_DIR}
    LINKER:-Map=${CMAKE_CURRENT_BINARY_DIR}/${name}.map ${LANDER_GUARD_OPTIONS}
    # newlib's assembly objects (memset, strlen) carry no .note.GNU-stack, which binutils takes as
    # asking for an executable stack and warns about; nothing on this board executes from the stack.
    LINKER:-z,noexecstack)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS "${LANDER_LINKER_SCRIPT};${LANDER_TARGET_LD_DIR}/sections.ld")
endfunction()

# lander_target_test(NAME [LIBGCC_DOUBLE] SOURCES...): an image, the ctest test that runs it under
# QEMU, and two checks of the linked ELF: its symbols (no heap, no exceptions, no libgcc double
# routine unless LIBGCC_DOUBLE) and its memory use (from the map).
function(lander_target_test name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "LIBGCC_DOUBLE" "" "")
  lander_target_image(${name} ${arg_UNPARSED_ARGUMENTS})
  add_test(NAME ${name} COMMAND ${name})
  add_test(NAME ${name}_symbols COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DELF=$<TARGET_FILE:${name}>
    -DLIBGCC_DOUBLE=${arg_LIBGCC_DOUBLE} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_symbols.cmake)
  add_test(NAME ${name}_memory COMMAND ${CMAKE_COMMAND} -DMAP=${CMAKE_CURRENT_BINARY_DIR}/${name}.map
    -DNAME=${name} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/map_usage.cmake)
  set_tests_properties(${name} PROPERTIES TIMEOUT 60)
endfunction()

# The symbol check itself must fail on what it is there to find: fed the nm lines of
# cmake/testdata/symbols_DATA.txt by a stand-in nm, it must print EXPECT.
function(lander_symbol_check_test data expect)
  set(dir ${CMAKE_CURRENT_SOURCE_DIR}/cmake/testdata)
  add_test(NAME target_symbol_check_finds_${data} COMMAND ${CMAKE_COMMAND}
    -DNM=${dir}/fake_nm.sh -DELF=${dir}/symbols_${data}.txt -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_symbols.cmake)
  set_tests_properties(target_symbol_check_finds_${data} PROPERTIES PASS_REGULAR_EXPRESSION "${expect}")
endfunction()
lander_symbol_check_test(malloc "linked in: malloc")
lander_symbol_check_test(libgcc_dmul "__aeabi_dmul, __muldf3")

# The tile-coder golden set as a header: states, statuses, digests and family weights.
set(LANDER_GOLDEN_TILES ${PROJECT_SOURCE_DIR}/tests/golden/tiles.txt)
set(LANDER_GOLDEN_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/golden_tiles.hpp)
add_custom_command(OUTPUT ${LANDER_GOLDEN_HEADER}
  COMMAND ${CMAKE_COMMAND} -DIN=${LANDER_GOLDEN_TILES} -DOUT=${LANDER_GOLDEN_HEADER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/golden_tiles.cmake
  DEPENDS ${LANDER_GOLDEN_TILES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/golden_tiles.cmake
  COMMENT "Generating golden_tiles.hpp from tests/golden/tiles.txt" VERBATIM)

# Startup, FPU, .data/.bss, static constructors, stack paint, and the instruction-count formula.
lander_target_test(target_runtime pil/runtime_check.cpp)

# The firmware encoder against the host's golden digests, bit for bit.
lander_target_test(target_golden_tiles pil/golden_tiles.cpp ${LANDER_GOLDEN_HEADER})
target_include_directories(target_golden_tiles PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

# The target's double arithmetic against the host's, group by group (tests/golden/arith.txt).
set(LANDER_GOLDEN_ARITH_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/golden_arith.hpp)
add_custom_command(OUTPUT ${LANDER_GOLDEN_ARITH_HEADER}
  COMMAND ${CMAKE_COMMAND} -DIN=${PROJECT_SOURCE_DIR}/tests/golden/arith.txt -DOUT=${LANDER_GOLDEN_ARITH_HEADER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/golden_arith.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/tests/golden/arith.txt ${CMAKE_CURRENT_SOURCE_DIR}/cmake/golden_arith.cmake
  COMMENT "Generating golden_arith.hpp from tests/golden/arith.txt" VERBATIM)
lander_target_test(target_arith pil/arith_check.cpp ${LANDER_GOLDEN_ARITH_HEADER})
target_include_directories(target_arith PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

# Every soft-float helper of lander_fw (src/soft_double.cpp) takes one instruction count whatever
# its operands: one JSON line of the counts.
lander_target_test(target_soft_double_timing LIBGCC_DOUBLE pil/soft_double_timing.cpp)
# The flag-setting comparisons' assembly saves only core registers around lander_soft_double_flags:
# the linked function must be integer code without calls (this image links it).
add_test(NAME target_soft_double_flags_integer_only COMMAND ${CMAKE_COMMAND} -DOBJDUMP=${CMAKE_OBJDUMP}
  -DELF=$<TARGET_FILE:target_soft_double_timing> -DFUNCTION=lander_soft_double_flags
  -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_integer_only.cmake)
# And that check must fail on what it is there to find (cmake/testdata/disassembly_DATA.txt).
foreach(data vfp call)
  add_test(NAME target_integer_only_check_finds_${data} COMMAND ${CMAKE_COMMAND}
    -DOBJDUMP=${CMAKE_CURRENT_SOURCE_DIR}/cmake/testdata/fake_objdump.sh
    -DELF=${CMAKE_CURRENT_SOURCE_DIR}/cmake/testdata/disassembly_${data}.txt -DFUNCTION=lander_soft_double_flags
    -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_integer_only.cmake)
endforeach()
set_tests_properties(target_integer_only_check_finds_vfp PROPERTIES PASS_REGULAR_EXPRESSION "\n +vmov r0, s0\n")
set_tests_properties(target_integer_only_check_finds_call PROPERTIES PASS_REGULAR_EXPRESSION "\n +bl 30c0 <memcpy>\n")

# The controller's contraction check, compiled with -ffp-contract=fast (after the toolchain's off):
# the M7 fuses double multiply-adds, the M4F (software doubles) cannot.
lander_target_test(target_contraction_probe pil/contraction_probe.cpp)
set_source_files_properties(pil/contraction_probe.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=fast)
if(LANDER_TARGET_CPU STREQUAL "cortex-m7")
  target_compile_definitions(target_contraction_probe PRIVATE LANDER_EXPECT_UNFUSED=0)
else()
  target_compile_definitions(target_contraction_probe PRIVATE LANDER_EXPECT_UNFUSED=1)
endif()

# Instruction count and stack of one encode call (paper configuration): one JSON line.
lander_target_test(target_encode_timing pil/encode_timing.cpp ${LANDER_GOLDEN_HEADER})
target_include_directories(target_encode_timing PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

# A fault must be reported and end the run with kExitFault, not hang.
lander_target_image(target_fault_probe pil/fault_probe.cpp)
list(GET CMAKE_CROSSCOMPILING_EMULATOR 0 lander_runner)
add_test(NAME target_fault_handler COMMAND ${CMAKE_COMMAND}
  -DRUNNER=${lander_runner} -DBOARD=${LANDER_TARGET_BOARD} -DIMAGE=$<TARGET_FILE:target_fault_probe> -DEXPECT_CODE=3
  "-DEXPECT_REGEX=lander target: fault: exception 3 \\(HardFault\\)"
  -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/expect_run.cmake)
set_tests_properties(target_fault_handler PROPERTIES TIMEOUT 60)

# So must a stack overflow.
lander_target_image(target_stack_overflow_probe pil/stack_overflow_probe.cpp)
add_test(NAME target_stack_overflow COMMAND ${CMAKE_COMMAND}
  -DRUNNER=${lander_runner} -DBOARD=${LANDER_TARGET_BOARD} -DIMAGE=$<TARGET_FILE:target_stack_overflow_probe>
  -DEXPECT_CODE=3 "-DEXPECT_REGEX=lander target: stack overflow"
  -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/expect_run.cmake)
set_tests_properties(target_stack_overflow PROPERTIES TIMEOUT 60)

# The guard itself: images that allocate or throw must fail to link. They are built by the tests
# only (EXCLUDE_FROM_ALL), one at a time since they share this build tree.
foreach(probe malloc new exception)
  lander_target_image(target_heap_probe_${probe} pil/heap_probe_${probe}.cpp)
  set_target_properties(target_heap_probe_${probe} PROPERTIES EXCLUDE_FROM_ALL ON)
endforeach()
set(expect_malloc "undefined reference to `__wrap_(malloc|free)'")
set(expect_new "undefined reference to `__wrap__Z(nw|dl)")
set(expect_exception "undefined reference to `__wrap_(__cxa_|_ZSt[0-9]+__throw_)")
foreach(probe malloc new exception)
  add_test(NAME target_heap_guard_${probe} COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR}
    -DTARGET=target_heap_probe_${probe} "-DEXPECT=${expect_${probe}}"
    -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/expect_build_failure.cmake)
  set_tests_properties(target_heap_guard_${probe} PROPERTIES RESOURCE_LOCK lander_build_tree TIMEOUT 120)
endforeach()

# ---------------------------------------------------------------------------------------------
# The frozen controller on the target. Its inputs come from the host tools (the release build's
# `lander`): policies as `lander export --cpp` sources, and controller-in-the-loop streams recorded
# on the host with `lander record`.
# LANDER_HOST_LANDER (the cache entry lander_embed.cmake declares) empty: the release preset's.
if(NOT LANDER_HOST_LANDER)
  set(LANDER_HOST_LANDER "${PROJECT_SOURCE_DIR}/build/release/learner/lander")
endif()
if(NOT EXISTS "${LANDER_HOST_LANDER}")
  string(CONCAT lander_no_host "No host lander at ${LANDER_HOST_LANDER}: the controller PIL and timing images are not built. "
    "Build the release preset first (./test.sh does) and configure this preset again, or set LANDER_HOST_LANDER.")
  message(WARNING "${lander_no_host}")
  # One failing test stands for the missing ones, so that a ctest run of this preset cannot pass
  # with half of its tests quietly absent.
  add_test(NAME target_pil_needs_host_lander COMMAND ${CMAKE_COMMAND} -E echo "${lander_no_host}")
  set_tests_properties(target_pil_needs_host_lander PROPERTIES WILL_FAIL TRUE)
  return()
endif()
enable_language(ASM)
set(lander_gen ${CMAKE_CURRENT_BINARY_DIR}/generated)

# lander_pil_test(NAME BLOB EPISODES [RECORD_ARGS...]): processor in the loop, bit for bit. The
# host flies BLOB for EPISODES episodes (`lander record`, seed 7, plus clipped, wrapped and
# non-finite inputs; RECORD_ARGS such as --stochastic), and the image replays the stream through
# the controller built from BLOB's `export --cpp` source, seeded 7 as well.
set(lander_pil_seed 7)
function(lander_pil_test name blob episodes)
  set(stream ${lander_gen}/${name}.stream)
  add_custom_command(OUTPUT ${stream}
    COMMAND ${LANDER_HOST_LANDER} record ${blob} ${ARGN} --episodes ${episodes} --seed ${lander_pil_seed} --out ${stream}
    DEPENDS ${blob} ${LANDER_HOST_LANDER}
    COMMENT "Recording the host controller-in-the-loop stream of ${name}" VERBATIM)
  lander_target_test(${name} pil/controller_pil.cpp)
  lander_embed_policy(TARGET ${name} BLOB ${blob} NAMESPACE lander_policy OUTPUT policy_src)
  target_compile_definitions(${name} PRIVATE LANDER_POLICY_SOURCE="${policy_src}" LANDER_PIL_SEED=${lander_pil_seed})
  lander_embed_file(TARGET ${name} FILE ${stream} SYMBOL lander_stream)
endfunction()

# Greedy: the committed small policy (tests/golden, hash bits 15) in f32 and i16, 20 episodes.
set(pil_blob_f32 ${PROJECT_SOURCE_DIR}/tests/golden/policy_h15.llpb)
set(pil_blob_i16 ${PROJECT_SOURCE_DIR}/tests/golden/policy_h15_i16.llpb)
foreach(dtype f32 i16)
  lander_pil_test(target_pil_${dtype} ${pil_blob_${dtype}} 20)
endforeach()

# The stochastic mode: a policy with sigma tables (hash bits 15, trained 2,000 episodes at build
# time, so that mu and sigma vary from state to state), flown sampled for 60 episodes.
add_custom_command(OUTPUT ${lander_gen}/sigma_f32.llpb ${lander_gen}/sigma_i16.llpb
  COMMAND ${LANDER_HOST_LANDER} train --hash-bits 15 --episodes 2000 --seed 1 --out ${lander_gen}/sigma-run --force --quiet
  COMMAND ${LANDER_HOST_LANDER} export ${lander_gen}/sigma-run --with-sigma --out ${lander_gen}/sigma_f32.llpb
  COMMAND ${LANDER_HOST_LANDER} export ${lander_gen}/sigma-run --with-sigma --out ${lander_gen}/sigma_i16.llpb --dtype i16
  DEPENDS ${LANDER_HOST_LANDER}
  COMMENT "Training and exporting a policy with sigma tables (hash bits 15, 2,000 episodes)" VERBATIM)
foreach(dtype f32 i16)
  lander_pil_test(target_pil_stochastic_${dtype} ${lander_gen}/sigma_${dtype}.llpb 60 --stochastic)
endforeach()

# A policy exported for another configuration must not compile into a controller of this one.
add_library(target_config_mismatch_probe OBJECT EXCLUDE_FROM_ALL pil/config_mismatch_probe.cpp)
target_link_libraries(target_config_mismatch_probe PRIVATE lander_fw lander_flags lander_embedded_flags)
lander_embed_policy(TARGET target_config_mismatch_probe BLOB ${pil_blob_f32} NAMESPACE lander_policy OUTPUT probe_src)
target_compile_definitions(target_config_mismatch_probe PRIVATE LANDER_POLICY_SOURCE="${probe_src}"
  LANDER_CONTROLLER_CONFIG=lander::fw::PaperConfig)
add_test(NAME target_config_mismatch COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR}
  -DTARGET=target_config_mismatch_probe "-DEXPECT=exported for another tile-coder configuration"
  -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/expect_build_failure.cmake)
set_tests_properties(target_config_mismatch PROPERTIES RESOURCE_LOCK lander_build_tree TIMEOUT 120)

# Timing of the paper configuration's control step. The weights do not change the instruction
# path, so an untrained policy (one episode) serves; f32 and i16 tables.
add_custom_command(OUTPUT ${lander_gen}/paper_f32.llpb ${lander_gen}/paper_i16.llpb
  COMMAND ${LANDER_HOST_LANDER} train --episodes 1 --seed 1 --out ${lander_gen}/paper-run --force --quiet
  COMMAND ${LANDER_HOST_LANDER} export ${lander_gen}/paper-run --out ${lander_gen}/paper_f32.llpb
  COMMAND ${LANDER_HOST_LANDER} export ${lander_gen}/paper-run --out ${lander_gen}/paper_i16.llpb --dtype i16
  DEPENDS ${LANDER_HOST_LANDER}
  COMMENT "Exporting an untrained paper-configuration policy (f32, i16)" VERBATIM)
foreach(dtype f32 i16)
  set(image target_timing_${dtype}_image)
  lander_target_image(${image} pil/controller_timing.cpp)
  lander_embed_policy(TARGET ${image} BLOB ${lander_gen}/paper_${dtype}.llpb NAMESPACE lander_policy OUTPUT policy_src)
  target_compile_definitions(${image} PRIVATE LANDER_POLICY_SOURCE="${policy_src}")
  # A stack of 8 KiB is plenty (the measured peak is reported); the default 64 KiB would count as RAM.
  target_link_options(${image} PRIVATE LINKER:--defsym=__stack_size=8192)
  set(test target_timing)
  if(dtype STREQUAL "i16")
    set(test target_timing_i16)
  endif()
  add_test(NAME ${test} COMMAND ${CMAKE_COMMAND} -DRUNNER=${lander_runner} -DBOARD=${LANDER_TARGET_BOARD}
    -DIMAGE=$<TARGET_FILE:${image}> -DMAP=${CMAKE_CURRENT_BINARY_DIR}/${image}.map
    -DMAP_SCRIPT=${CMAKE_CURRENT_SOURCE_DIR}/cmake/map_usage.cmake
    -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/timing_report.cmake)
  add_test(NAME ${test}_symbols COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DELF=$<TARGET_FILE:${image}>
    -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_symbols.cmake)
  set_tests_properties(${test} PROPERTIES TIMEOUT 120)
endforeach()
