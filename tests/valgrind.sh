#!/usr/bin/env bash
# valgrind memcheck over a host build's unit tests, controller-in-the-loop tests and fuzz-corpus
# replays (docs/reliability.md): any invalid access, use of uninitialised memory or leak fails it.
#   tests/valgrind.sh [BUILD_DIR]   (default build/release; a gcc or clang build without sanitizers)
# Skipped under valgrind, each covered natively and under ASan+UBSan instead:
#   test_learner's five training runs (one worker, smoke run, two workers, the deferred lockstep,
#     the lone Hogwild agent's lockstep): 0.5-10 s each natively, minutes under valgrind's ~50x
#     slowdown;
#   test_math: 2.9 s of arithmetic over 10^6 arguments natively, no memory of its own to check;
#   test_soft_double: the same (integer arithmetic on 10^6 operand pairs a test case);
#   test_reliability's 10^6-observation property test: same reason (its corruption matrices run);
#   test_crash_safety: it runs `lander` in child processes and kills them; valgrind would only see
#     the parent's fork/exec and waits (the checkpoint I/O itself runs here in test_learner).
set -uo pipefail
build=${1:-build/release}
tests="$build/tests"
if ! command -v valgrind >/dev/null; then
  echo "valgrind.sh: valgrind is not installed (Debian package valgrind)" >&2
  exit 2
fi
corpus="$(cd "$(dirname "$0")" && pwd)/fuzz/corpus"
# executable|Catch2 test specs, separated by ";" (all must hold; empty: every test case)|extra arguments
# The longest first: test_learner's cases are split in two so that both cores share them.
cases=(
  "test_learner|~one worker*;~a smoke run learns*;~several workers share*;~deferred writes learn*;~a Hogwild agent alone*;~the AVX2 loops learn*|"
  "test_learner|the AVX2 loops learn*|"
  "test_sim||"
  "test_episode||"
  "test_tile_coder||"
  "test_golden||"
  "test_golden_O0||"
  "test_controller||"
  "test_baseline||"
  "test_no_heap||"
  "test_io_faults||"
  "test_reliability|~[heavy]|"
  "fuzz/fuzz_blob_replay||$corpus/blob"
  "fuzz/fuzz_checkpoint_replay||$corpus/checkpoint"
  "fuzz/fuzz_config_replay||$corpus/config"
  "fuzz/fuzz_episodes_replay||$corpus/episodes"
  "fuzz/fuzz_experiment_replay||$corpus/experiment"
  "fuzz/fuzz_observation_replay||$corpus/observation"
)
# One case a core at a time: each is single-threaded (test_learner's two-worker cases are skipped).
jobs_max=${LANDER_VALGRIND_JOBS:-$(nproc 2>/dev/null || echo 2)}
mkdir -p "$build/valgrind-logs"
run_case() {
  local exe spec extra
  IFS='|' read -r exe spec extra <<<"$1"
  local args=() specs=()
  # One argument per spec: Catch2 ANDs separate arguments but ORs the parts of a comma list.
  [ -n "$spec" ] && IFS=';' read -r -a specs <<<"$spec" && args+=("${specs[@]}")
  [ -n "$extra" ] && args+=("$extra")
  local log
  log="$build/valgrind-logs/$(basename "$exe")-$2.log"
  local t0=$EPOCHREALTIME
  # nouserintercepts: test_no_heap and test_baseline replace operator new/malloc to count calls; valgrind
  # must track the libc allocations underneath, not swap out the counting functions themselves.
  valgrind -q --error-exitcode=1 --leak-check=full --soname-synonyms=somalloc=nouserintercepts "$tests/$exe" "${args[@]}" >"$log" 2>&1
  local rc=$?
  local t
  t=$(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }')
  if [ $rc -eq 0 ]; then
    echo "valgrind: $exe ${spec:+($spec) }passed in ${t}s"
    return 0
  fi
  # One block, so that parallel cases do not interleave their lines.
  printf 'valgrind: %s FAILED (exit %s) in %ss; log %s\n%s\n' "$exe" "$rc" "$t" "$log" "$(tail -40 "$log")"
  return 1
}
status=0
start=$(date +%s)
running=0
for i in "${!cases[@]}"; do
  if [ "$running" -ge "$jobs_max" ]; then
    wait -n || status=1
    running=$((running - 1))
  fi
  run_case "${cases[$i]}" "$i" &
  running=$((running + 1))
done
while [ "$running" -gt 0 ]; do
  wait -n || status=1
  running=$((running - 1))
done
echo "valgrind: $(($(date +%s) - start)) s in all ($jobs_max at a time)"
exit $status
