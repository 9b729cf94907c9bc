#!/usr/bin/env bash
# Builds and runs every test with ctest: the release (gcc), clang and ASan+UBSan host builds, the
# multi-worker learner tests under ThreadSanitizer, then the
# Cortex-M7 and Cortex-M4F cross builds, whose images ctest runs under QEMU; then valgrind memcheck
# of the release build's tests and a bounded libFuzzer run of every fuzz target.
# Installs missing Debian packages itself.
set -euo pipefail
cd "$(dirname "$0")"
. toolchains/ensure-packages.sh
ensure_packages "${LANDER_BUILD_PACKAGES[@]}" clang-14 libclang-rt-14-dev libbenchmark-dev \
  "${LANDER_SWEEP_PACKAGES[@]}" \
  "${LANDER_TARGET_PACKAGES[@]}" valgrind

jobs=$(nproc 2>/dev/null || echo 2)
# Each stage reports its wall time, so that a slow CI log shows where the minutes went. SECONDS
# counts from the script's start, so the first stage, "packages", includes ensure_packages.
stage_start=0
stage_done() {
  echo "== $1: done in $((SECONDS - stage_start)) s ($((SECONDS / 60)) min $((SECONDS % 60)) s since the start)"
  stage_start=$SECONDS
}
stage_done "packages"
for preset in release clang asan tsan cortex-m7 cortex-m4f; do
  echo "== $preset: configure, build, test"
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j "$jobs"
  # clang 14's ThreadSanitizer cannot map its shadow memory under the address randomisation of
  # newer kernels (vm.mmap_rnd_bits > 28): run it with randomisation off.
  run=()
  [ "$preset" = tsan ] && run=(setarch "$(uname -m)" -R)
  "${run[@]}" ctest --preset "$preset" -j "$jobs"
  stage_done "$preset"
done
# Hardening (docs/reliability.md): memcheck of the release build's tests, then each libFuzzer target
# for a bounded time (LANDER_FUZZ_SECONDS, default 40; two at a time); a finding fails the run.
echo "== valgrind: memcheck of the release build's unit and controller-in-the-loop tests"
tests/valgrind.sh build/release
stage_done valgrind
fuzz_seconds=${LANDER_FUZZ_SECONDS:-40}
echo "== fuzz: configure, build, run each fuzzer for $fuzz_seconds s"
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j "$jobs"
tests/fuzz/run-fuzzers.sh build/fuzz "$fuzz_seconds" 2
stage_done fuzz
echo "== all test suites passed in $((SECONDS / 60)) min $((SECONDS % 60)) s"
