# Turns tests/golden/tiles.txt into a C++ header for the target images: the states (the file's %a
# hex floats are C++ hexadecimal floating literals as they stand), their encode status and FNV-1a
# digest, and the family weights. Run at build time:
#   cmake -DIN=tests/golden/tiles.txt -DOUT=golden_tiles.hpp -P golden_tiles.cmake
if(NOT IN OR NOT OUT)
  message(FATAL_ERROR "usage: cmake -DIN=tiles.txt -DOUT=header.hpp -P golden_tiles.cmake")
endif()

function(to_literal token out)
  if(token MATCHES "^-?nan$")
    set(lit "::lander::fw::math::kNaN")
  elseif(token STREQUAL "inf")
    set(lit "::lander::fw::math::kInf")
  elseif(token STREQUAL "-inf")
    set(lit "-::lander::fw::math::kInf")
  elseif(token MATCHES "^-?0x[0-9a-f]+(\\.[0-9a-f]*)?p[-+][0-9]+$")
    set(lit "${token}")
  else()
    message(FATAL_ERROR "golden_tiles: not a %a number: '${token}'")
  endif()
  set(${out} "${lit}" PARENT_SCOPE)
endfunction()

file(STRINGS "${IN}" lines)
set(states "")
set(count 0)
set(weights "")
set(weight_count 0)
set(weight_sum "")
foreach(line IN LISTS lines)
  if(line MATCHES "^#" OR line STREQUAL "")
    continue()
  elseif(line MATCHES "^weights (.*)$")
    string(REPLACE " " ";" tokens "${CMAKE_MATCH_1}")
    foreach(t IN LISTS tokens)
      to_literal("${t}" lit)
      string(APPEND weights "    ${lit},\n")
      math(EXPR weight_count "${weight_count} + 1")
    endforeach()
  elseif(line MATCHES "^weight_sum ([^ ]+)$")
    to_literal("${CMAKE_MATCH_1}" weight_sum)
  elseif(line MATCHES "^([^|]+) \\| ([0-9]+) \\| ([0-9a-f]+)$")
    set(status "${CMAKE_MATCH_2}")
    set(digest "${CMAKE_MATCH_3}")
    string(STRIP "${CMAKE_MATCH_1}" values)
    string(REPLACE " " ";" tokens "${values}")
    list(LENGTH tokens n)
    if(NOT n EQUAL 6)
      message(FATAL_ERROR "golden_tiles: expected 6 values in: ${line}")
    endif()
    set(lits "")
    foreach(t IN LISTS tokens)
      to_literal("${t}" lit)
      list(APPEND lits "${lit}")
    endforeach()
    list(JOIN lits ", " joined)
    string(APPEND states "    {{{${joined}}}, ${status}, 0x${digest}ULL},\n")
    math(EXPR count "${count} + 1")
  else()
    message(FATAL_ERROR "golden_tiles: unexpected line: ${line}")
  endif()
endforeach()
if(count EQUAL 0 OR weight_count EQUAL 0 OR weight_sum STREQUAL "")
  message(FATAL_ERROR "golden_tiles: ${IN} has no states, weights or weight_sum")
endif()

set(text "// Generated from tests/golden/tiles.txt by firmware/target/cmake/golden_tiles.cmake: do not edit.
#pragma once
#include <cstdint>

#include \"lander/fw/math.hpp\"
#include \"lander/fw/tile_coder.hpp\"

namespace lander::target::golden {

struct TileState {
  fw::Observation observation;
  std::uint8_t status;  // fw::EncodeStatus bits
  std::uint64_t digest;  // FNV-1a 64 over the hashed indices (little-endian uint32 each)
};

inline constexpr int kTileStateCount = ${count};
inline constexpr TileState kTileStates[kTileStateCount] = {
${states}};

inline constexpr int kWeightCount = ${weight_count};
inline constexpr double kWeights[kWeightCount] = {
${weights}};
inline constexpr double kWeightSum = ${weight_sum};

}  // namespace lander::target::golden
")
# Written only when it changes, so an unchanged golden file rebuilds nothing.
file(WRITE "${OUT}.tmp" "${text}")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUT}.tmp")
