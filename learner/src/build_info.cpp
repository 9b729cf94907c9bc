#include "lander/learn/build_info.hpp"

#define LANDER_STRINGIFY2(x) #x
#define LANDER_STRINGIFY(x) LANDER_STRINGIFY2(x)

namespace lander::learn {

const char* build_compiler() {
#if defined(__clang__)
  return "Clang " LANDER_STRINGIFY(__clang_major__) "." LANDER_STRINGIFY(__clang_minor__) "." LANDER_STRINGIFY(
      __clang_patchlevel__);
#elif defined(__GNUC__)
  return "GCC " LANDER_STRINGIFY(__GNUC__) "." LANDER_STRINGIFY(__GNUC_MINOR__) "." LANDER_STRINGIFY(
      __GNUC_PATCHLEVEL__);
#else
  return "an unknown compiler";
#endif
}

BuildId this_build() { return {build_commit(), build_compiler()}; }

std::string build_description() { return this_build().description(); }

}  // namespace lander::learn
