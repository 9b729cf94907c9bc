#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build (preset fuzz) for a bounded time, two at a time, from
# its committed seed corpus (tests/fuzz/corpus/NAME) plus a working corpus in the build directory.
# Any crash, sanitizer report, failed check, leak, timeout (-timeout) or memory blow-up fails the
# run; the reproducer is left in BUILD/fuzz-artifacts/. Prints each fuzzer's executions, exec/s
# and coverage, and writes them to BUILD/fuzz-summary.txt.
#   tests/fuzz/run-fuzzers.sh [BUILD_DIR [SECONDS [PARALLEL]]]   (defaults: build/fuzz 40 2)
set -uo pipefail
build=${1:-build/fuzz}
seconds=${2:-40}
parallel=${3:-2}
list="$build/fuzzers.txt"
if [ ! -s "$list" ]; then
  echo "run-fuzzers: $list not found: configure and build the fuzz preset first" >&2
  exit 2
fi
logs="$build/fuzz-logs"
artifacts="$build/fuzz-artifacts"
work="$build/fuzz-corpus"
mkdir -p "$logs" "$artifacts" "$work"

run_one() {  # name exe seeds dict
  local name=$1 exe=$2 seeds=$3 dict=$4
  # A fresh working corpus each run, so the figures describe this run from the committed seeds.
  rm -rf "${work:?}/$name" && mkdir -p "$work/$name"
  local extra=()
  [ -n "$dict" ] && extra+=("-dict=$dict")
  "$exe" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
    -artifact_prefix="$artifacts/$name-" "${extra[@]}" "$work/$name" "$seeds" >"$logs/$name.log" 2>&1
  echo $? >"$logs/$name.rc"
}

start=$(date +%s)
running=0
while IFS='|' read -r name exe seeds dict; do
  [ -z "$name" ] && continue
  echo "run-fuzzers: $name for ${seconds}s"
  run_one "$name" "$exe" "$seeds" "$dict" &
  running=$((running + 1))
  if [ "$running" -ge "$parallel" ]; then
    wait -n
    running=$((running - 1))
  fi
done <"$list"
wait

status=0
summary="$build/fuzz-summary.txt"
: >"$summary"
while IFS='|' read -r name exe seeds dict; do
  [ -z "$name" ] && continue
  log="$logs/$name.log"
  rc=$(cat "$logs/$name.rc" 2>/dev/null || echo 1)
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  corp=$(sed -n 's/.* corp: \([0-9]*\/[0-9A-Za-z]*\).*/\1/p' <<<"$last")
  line="$name: ${runs:-?} runs, ${rate:-?} exec/s, cov ${cov:-?} edges, ft ${ft:-?} features, corpus ${corp:-?}"
  if [ "$rc" != 0 ]; then
    line="$line: FAILED (exit $rc, log $log)"
    status=1
    grep -E 'ERROR|SUMMARY|runtime error|fuzz check failed|Test unit written' "$log" | head -20 >&2
  fi
  echo "$line" | tee -a "$summary"
done <"$list"
echo "run-fuzzers: $(($(date +%s) - start)) s in all; figures in $summary"
exit $status
