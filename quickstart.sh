#!/usr/bin/env bash
# The main job with built-in defaults: build, then fly the classical baseline controller and print
# its summary. Installs missing Debian packages itself.
set -euo pipefail
cd "$(dirname "$0")"
. toolchains/ensure-packages.sh
ensure_packages "${LANDER_BUILD_PACKAGES[@]}"

cmake --preset release >/dev/null
cmake --build --preset release --target lander

echo "== baseline controller, 200 episodes (lander baseline --episodes 200 --seed 1)"
build/release/learner/lander baseline --episodes 200 --seed 1
