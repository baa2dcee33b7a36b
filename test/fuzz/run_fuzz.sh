#!/usr/bin/env bash
# Runs libFuzzer targets for a time each and prints one line per target:
#   fuzz_can_frames: 1234567 executions, cov 210, ft 640, corpus 85, crashes 0 (60 s)
# then exits non-zero if any target crashed, hung (-timeout) or ran out of memory; the input
# that did it is in FUZZ_DIR/artifacts/<target>/ and the output in FUZZ_DIR/logs/<target>.log.
#
#   test/fuzz/run_fuzz.sh FUZZ_DIR SECONDS [TARGET...]     (default: every FUZZ_DIR/bin/fuzz_*)
#
# Each target starts from its committed seeds (test/fuzz/corpus/<target>/, read only), the files
# the project ships for its parser as they are now (shipped_seeds below, staged into
# FUZZ_DIR/shipped/<target>/ each run, so an edited config or URDF is a seed without a copy to keep
# up to date) and the inputs earlier runs found (FUZZ_DIR/corpus/<target>/, where new ones are
# written).
set -uo pipefail
dir=${1:?usage: run_fuzz.sh FUZZ_DIR SECONDS [TARGET...]}
seconds=${2:?usage: run_fuzz.sh FUZZ_DIR SECONDS [TARGET...]}
shift 2
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for bin in "$dir"/bin/fuzz_*; do [ -x "$bin" ] && targets+=("$(basename "$bin")"); done
fi
[ ${#targets[@]} -gt 0 ] || { echo "run_fuzz.sh: no targets in $dir/bin" >&2; exit 1; }

# The shipped inputs of the targets whose parser reads files the project ships.
shipped_seeds() {
  case "$1" in
    fuzz_config) ls config/*.json ;;
    fuzz_urdf) ls config/urdf/*.urdf ;;
    fuzz_world_motion) ls config/world/*.json ;;
  esac
}

failed=0
for name in "${targets[@]}"; do
  bin="$dir/bin/$name"
  log="$dir/logs/$name.log"
  mkdir -p "$dir/corpus/$name" "$dir/artifacts/$name" "$dir/logs" "test/fuzz/corpus/$name"
  rm -rf "$dir/shipped/$name" && mkdir -p "$dir/shipped/$name"
  shipped=$(shipped_seeds "$name")
  [ -z "$shipped" ] || cp $shipped "$dir/shipped/$name/"
  # -timeout: an input taking longer is a hang, reported like a crash. Leaks are not checked
  # (-detect_leaks=0): urdfdom's and tinyxml's static state would be counted on every run.
  "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -detect_leaks=0 -print_final_stats=1 \
    -artifact_prefix="$dir/artifacts/$name/" "$dir/corpus/$name" "test/fuzz/corpus/$name" "$dir/shipped/$name" \
    >"$log" 2>&1
  status=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]\+\).*/\1/p' "$log" | tail -n 1)
  stats=$(grep -E '^#[0-9]+.*cov: [0-9]+ ft: [0-9]+' "$log" | tail -n 1)
  cov=$(sed -n 's/.*cov: \([0-9]\+\).*/\1/p' <<<"$stats")
  ft=$(sed -n 's/.*ft: \([0-9]\+\).*/\1/p' <<<"$stats")
  corp=$(sed -n 's/.*corp: \([0-9]\+\).*/\1/p' <<<"$stats")
  # libFuzzer stops at the first failing input and writes it out: one artifact, one crash.
  crashes=$(grep -c 'Test unit written to' "$log")
  if [ "$status" -ne 0 ] && [ "$crashes" -eq 0 ]; then crashes=1; fi
  printf '%s: %s executions, cov %s, ft %s, corpus %s, crashes %s (%s s)\n' "$name" "${execs:-?}" "${cov:-?}" \
    "${ft:-?}" "${corp:-?}" "$crashes" "$seconds"
  if [ "$crashes" -gt 0 ]; then
    failed=1
    grep -E 'ERROR|SUMMARY|Test unit written to|^    #[0-9] ' "$log" | head -n 12 | sed 's/^/    /'
  fi
done
exit "$failed"
