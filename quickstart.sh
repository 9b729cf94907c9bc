#!/usr/bin/env bash
# The main job with built-in defaults: train a policy with the paper's configuration, export it as
# firmware blobs (f32 and i16), fly the frozen controller in the loop, and print its summary next
# to the classical baseline's. Installs missing Debian packages itself. About two minutes.
set -euo pipefail
cd "$(dirname "$0")"
. toolchains/ensure-packages.sh
ensure_packages "${LANDER_BUILD_PACKAGES[@]}"

cmake --preset release >/dev/null
cmake --build --preset release --target lander
lander=build/release/learner/lander
run=runs/quickstart

echo "== 1. train: paper settings, 20,000 episodes, seed 1 (lander train --out $run)"
"$lander" train --episodes 20000 --seed 1 --out "$run" --force

echo "== 2. export the frozen policy (lander export)"
"$lander" export "$run" --out "$run/policy.llpb"
"$lander" export "$run" --out "$run/policy_i16.llpb" --dtype i16

echo "== 3. fly it in the loop: the firmware controller at 2 Hz in the 20 Hz simulator, 1,000 episodes"
learned=$("$lander" fly "$run/policy.llpb" --episodes 1000 --seed 1)
learned_i16=$("$lander" fly "$run/policy_i16.llpb" --episodes 1000 --seed 1)
baseline=$("$lander" baseline --episodes 1000 --seed 1)
echo "learned (f32): $learned"
echo "learned (i16): $learned_i16"
echo "baseline     : $baseline"

echo "== summary (same 1,000 initial states)"
printf '%-14s %10s %10s %12s %12s\n' controller landing crash "mean |x| m" "mean return"
for row in "learned-f32|$learned" "learned-i16|$learned_i16" "baseline|$baseline"; do
  name=${row%%|*}; json=${row#*|}
  field() { echo "$json" | sed -E "s/.*\"$1\":([^,}]*).*/\1/"; }
  printf '%-14s %10.4f %10.4f %12.3f %12.4f\n' "$name" "$(field landing_rate)" "$(field crash_rate)" \
    "$(field mean_abs_x)" "$(field mean_return)"
done
