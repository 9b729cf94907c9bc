# Turns tests/golden/arith.txt (`lander golden arith`) into a C++ header for target_arith: the
# host's digest of each group of fw::arith_check, in file order. Run at build time:
#   cmake -DIN=tests/golden/arith.txt -DOUT=golden_arith.hpp -P golden_arith.cmake
if(NOT IN OR NOT OUT)
  message(FATAL_ERROR "usage: cmake -DIN=arith.txt -DOUT=header.hpp -P golden_arith.cmake")
endif()
file(STRINGS "${IN}" lines)
set(entries "")
set(count 0)
foreach(line IN LISTS lines)
  if(line MATCHES "^#" OR line STREQUAL "")
    continue()
  elseif(line MATCHES "^([a-z0-9_]+) ([0-9a-f]+)$")
    string(APPEND entries "    {\"${CMAKE_MATCH_1}\", 0x${CMAKE_MATCH_2}ULL},\n")
    math(EXPR count "${count} + 1")
  else()
    message(FATAL_ERROR "golden_arith: not a 'group digest' line: '${line}'")
  endif()
endforeach()
file(WRITE "${OUT}.tmp" "// Generated from ${IN} by golden_arith.cmake: do not edit.\n#pragma once\n#include <cstdint>\n\n"
  "struct GoldenArith {\n  const char* group;\n  std::uint64_t digest;\n};\n"
  "inline constexpr int kGoldenArithCount = ${count};\n"
  "inline constexpr GoldenArith kGoldenArith[] = {\n${entries}};\n")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
