# The target_timing test: runs the controller timing image and adds the image's flash and RAM use
# from its linker map, printing one JSON line: min_instructions, max_instructions,
# encode_instructions, flash_bytes, ram_bytes, stack_bytes (and the image's other fields).
#   cmake -DRUNNER=qemu-run.sh -DBOARD=... -DIMAGE=x.elf -DMAP=x.map -DMAP_SCRIPT=map_usage.cmake -P timing_report.cmake
execute_process(COMMAND "${RUNNER}" "${BOARD}" "${IMAGE}" OUTPUT_VARIABLE out RESULT_VARIABLE rc)
string(REGEX MATCH "{\"image\"[^\n]*}" timing "${out}")
if(NOT rc EQUAL 0 OR NOT timing)
  message(FATAL_ERROR "timing image failed (exit ${rc}):\n${out}")
endif()
execute_process(COMMAND "${CMAKE_COMMAND}" -DMAP=${MAP} -DNAME=timing -P "${MAP_SCRIPT}"
  OUTPUT_VARIABLE mem ERROR_VARIABLE mem_err RESULT_VARIABLE mrc)
string(REGEX MATCH "{[^\n]*}" mem "${mem}${mem_err}")
if(NOT mrc EQUAL 0 OR NOT mem)
  message(FATAL_ERROR "map summary failed: ${mem}${mem_err}")
endif()
string(JSON flash GET "${mem}" code_bytes)
string(JSON ram GET "${mem}" ram_bytes)
string(JSON tables GET "${mem}" tables_bytes)
string(JSON stack_reserved GET "${timing}" stack_reserved_bytes)
# RAM besides the weight tables: .data, .bss and the stack reserved for the image.
string(JSON line SET "${timing}" flash_bytes "${flash}")
string(JSON line SET "${line}" ram_bytes "${ram}")
string(JSON line SET "${line}" tables_bytes "${tables}")
string(JSON line SET "${line}" stack_reserved_bytes "${stack_reserved}")
string(REGEX REPLACE "[\n ]+" "" line "${line}")
message("${line}")
