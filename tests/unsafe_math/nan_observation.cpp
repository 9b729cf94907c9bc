// Compiled with a flag that lets the compiler assume there are no NaNs but defines no macro the
// firmware could refuse (clang's -fno-honor-nans; with -fno-honor-infinities too it defines
// __FINITE_MATH_ONLY__, which the headers refuse): the encoder must still report every non-finite
// observation, since math::is_finite and is_nan test bits.
#include <bit>
#include <cstdint>
#include <cstdio>

#include "lander/fw/controller.hpp"

namespace {
constexpr lander::fw::Layout kLayout = lander::fw::make_layout(lander::fw::kPaperConfig);
std::uint32_t indices[kLayout.active];
}  // namespace

// The bad values as bit patterns behind volatile: under the flag a NaN the compiler can see may
// become anything (it assumes there is none), as a sensor's NaN cannot.
volatile std::uint64_t kBadBits[] = {0x7FF8000000000000ULL, 0xFFF8000000000000ULL, 0x7FF0000000000001ULL,
                                     0x7FF0000000000000ULL, 0xFFF0000000000000ULL};

int main() {
  using lander::fw::Observation;
  int failures = 0;
  for (int v = 0; v < 6; ++v) {
    for (const volatile std::uint64_t& bits : kBadBits) {
      const double bad = std::bit_cast<double>(static_cast<std::uint64_t>(bits));
      Observation obs{10.0, 5.0, 0.0, -1.0, 0.1, 0.0};
      obs[static_cast<std::size_t>(v)] = bad;
      const std::uint8_t status = lander::fw::encode(kLayout, obs, indices);
      if ((status & lander::fw::kEncodeNonFinite) == 0) {
        std::printf("variable %d = bits %016llx: status %u, not non-finite\n", v,
                    static_cast<unsigned long long>(bits), status);
        ++failures;
      }
    }
  }
  const Observation good{10.0, 5.0, 0.0, -1.0, 0.1, 0.0};
  if (lander::fw::encode(kLayout, good, indices) != lander::fw::kEncodeOk) {
    std::printf("a finite observation is reported as a fault\n");
    ++failures;
  }
  std::printf("%s\n", failures == 0 ? "non-finite observations detected" : "FAILED");
  return failures == 0 ? 0 : 1;
}
