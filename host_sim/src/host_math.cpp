#include "lander/sim/host_math.hpp"

namespace lander::sim {

std::string_view to_string(MathLibrary m) { return m == MathLibrary::portable ? "portable" : "libm"; }

std::optional<MathLibrary> parse_math_library(std::string_view name) {
  if (name == "libm") return MathLibrary::libm;
  if (name == "portable") return MathLibrary::portable;
  return std::nullopt;
}

}  // namespace lander::sim
