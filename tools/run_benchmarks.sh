#!/usr/bin/env bash
# Runs every benchmark binary; each prints its table and writes BUILD/bench/<name>.json.
set -euo pipefail
build=${1:-build}
mkdir -p "$build/bench"
status=0
for bin in "$build"/benchbin/bench_*; do
  [ -x "$bin" ] || continue
  echo "== $(basename "$bin")"
  "$bin" --out-dir "$build/bench" || status=1
done
exit $status
