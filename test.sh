#!/usr/bin/env bash
# Builds and runs every test with ctest: the release (gcc), clang and ASan+UBSan host builds, then the
# Cortex-M7 and Cortex-M4F cross builds, whose images ctest runs under QEMU.
# Installs missing Debian packages itself.
set -euo pipefail
cd "$(dirname "$0")"
. toolchains/ensure-packages.sh
ensure_packages "${LANDER_BUILD_PACKAGES[@]}" clang-14 libclang-rt-14-dev libbenchmark-dev \
  "${LANDER_TARGET_PACKAGES[@]}"

jobs=$(nproc 2>/dev/null || echo 2)
for preset in release clang asan cortex-m7 cortex-m4f; do
  echo "== $preset: configure, build, test"
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j "$jobs"
  ctest --preset "$preset" -j "$jobs"
done
echo "== all test suites passed"
