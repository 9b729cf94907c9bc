// Which build of lander this is, so that a run directory can say which build trained it
// (config.json's "build") and a sweep or report can say when its runs come from different builds.
#pragma once

#include <string>

#include "lander/sim/host_math.hpp"

namespace lander::learn {

// The git commit the binary was built from, with "-dirty" when tracked files differed from it, or
// "unknown" outside a git checkout (generated at every build by cmake/build_id.cmake).
const char* build_commit();

// The compiler and its version, e.g. "GCC 12.2.0" or "Clang 14.0.6".
const char* build_compiler();

// The math library as this process computes with it: its name and version, and a digest of the
// bits it returns for sin, cos, exp, log, log10 and erfc over fixed inputs, e.g. "glibc 2.36
// #9f1c0e5a2b7d4c83". The simulator and the learner call these, and glibc picks their
// implementation at run time by CPU (FMA and AVX2 variants against SSE2 ones) with different
// bits: the same binary and seed give another episode log on a CPU that selects another variant.
// Computed once per process (about 50,000 calls). With `--math portable`, "portable #..." (the same
// digest on every machine). The first form is the library the process uses now.
const std::string& math_library();
const std::string& math_library(sim::MathLibrary library);

// A build as a run directory's config.json records it. An empty commit is a build that recorded
// nothing (a run trained before lander recorded its builds); an empty libm, one that did not
// record its math library.
struct BuildId {
  std::string commit;
  std::string compiler;
  std::string libm;
  // As `lander --version`, the sweep and the report print it: "57e7d65abcde, GCC 12.2.0, glibc
  // 2.36 #9f1c0e5a2b7d4c83", or "an unrecorded build".
  std::string description() const {
    return commit.empty() ? "an unrecorded build" : commit + ", " + compiler + (libm.empty() ? "" : ", " + libm);
  }
  // The code alone, without the math library's digest: "57e7d65abcde GCC 12.2.0".
  std::string code() const { return commit.empty() ? "an unrecorded build" : commit + " " + compiler; }
  bool operator==(const BuildId&) const = default;
};

// This build, computing with the library the process uses now, or with `library` (what this build
// records in a run of that library).
BuildId this_build();
BuildId this_build(sim::MathLibrary library);
// this_build().description(), and this_build(library).description().
std::string build_description();
std::string build_description(sim::MathLibrary library);

}  // namespace lander::learn
