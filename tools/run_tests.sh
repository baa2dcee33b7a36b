#!/usr/bin/env bash
# Runs every test binary under BUILD/test and ends with one line "N passed, N failed"
# (tests counted across binaries; a binary that crashes or prints no summary counts as failed).
# The HIL run on vcan (tools/hil.sh) counts as one test, or says why it is skipped.
set -uo pipefail
build=${1:-build}
passed=0
failed=0
failed_names=()
logdir="$build/test-logs"
mkdir -p "$logdir"
for bin in "$build"/test/test_*; do
  [ -x "$bin" ] || continue
  name=$(basename "$bin")
  log="$logdir/$name.log"
  "$bin" --gtest_brief=1 >"$log" 2>&1
  status=$?
  p=$(sed -n 's/^\[  PASSED  \] \([0-9]\+\) tests\?\..*/\1/p' "$log" | tail -n1)
  f=$(sed -n 's/^\[  FAILED  \] \([0-9]\+\) tests\?, listed below:.*/\1/p' "$log" | tail -n1)
  p=${p:-0}
  f=${f:-0}
  if [ "$status" -ne 0 ] && [ "$f" -eq 0 ]; then
    f=1  # crashed or exited non-zero without a gtest failure summary
  fi
  passed=$((passed + p))
  failed=$((failed + f))
  if [ "$f" -gt 0 ]; then
    failed_names+=("$name")
    echo "FAIL $name (exit $status): see $log"
    grep -E '^\[  FAILED  \]|Failure|error' "$log" | head -n 20
  else
    echo "ok   $name ($p tests)"
  fi
done
# Hardware in the loop on vcan (tools/hil.sh), counted as one more test when it can run.
if [ -x tools/hil.sh ] && [ -x "$build/hil/hil_controller" ]; then
  log="$logdir/hil.log"
  tools/hil.sh "$build" >"$log" 2>&1
  status=$?
  if [ "$status" -eq 0 ]; then
    passed=$((passed + 1))
    echo "ok   hil ($(tail -n 1 "$log"))"
  elif [ "$status" -eq 77 ]; then
    echo "skip hil: $(tail -n 1 "$log")"
  else
    failed=$((failed + 1))
    failed_names+=("hil")
    echo "FAIL hil (exit $status): see $log"
    grep -E '^FAIL|^hil:' "$log" | head -n 20
  fi
fi
if [ ${#failed_names[@]} -gt 0 ]; then
  echo "failed binaries: ${failed_names[*]}"
fi
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ] && [ "$passed" -gt 0 ]
