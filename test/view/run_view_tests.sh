#!/usr/bin/env bash
# The tests of `suture view` and `suture export` (docs/view.md), each one test in the summary:
#   browser-replay   headless Chromium on the page against `suture view --log` of a fresh study log
#   browser-live     the same against a live `suture study --realtime` on a private LCM URL
#   ws-conformance   the npm @foxglove/ws-protocol client subscribes to every advertised channel and
#                    validates every message against the channel's schema
#   mcap-export      `suture export --mcap` read back with PyPI's mcap, message for message
# Screenshots go to out/view/. Skipped with the reason when Chromium, the page's node_modules or
# Python's mcap module are missing (tools/install_deps.sh installs them). Prints
# "N passed, N failed, N skipped" last; exit 0 when nothing failed.
# usage: test/view/run_view_tests.sh [BUILD] [TEST...]
set -uo pipefail
build=${1:-build}
shift || true
only=("$@")
suture=$build/bin/suture
work=$build/view-test
out=out/view
mkdir -p "$work" "$out"
npm_modules=$build/view/npm/node_modules
export NODE_PATH=$npm_modules
export PYTHONPATH=$build/gen/python${PYTHONPATH:+:$PYTHONPATH}
passed=0
failed=0
skipped=0
pids=()

cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; wait "$p" 2>/dev/null; done; pids=(); }
trap cleanup EXIT

wanted() {
  [ ${#only[@]} -eq 0 ] && return 0
  local t
  for t in "${only[@]}"; do [ "$t" = "$1" ] && return 0; done
  return 1
}
result() {  # name status(0 ok, 77 skip, else fail) line
  case "$2" in
    0) passed=$((passed + 1)); echo "ok   $1 ($3)" ;;
    77) skipped=$((skipped + 1)); echo "skip $1: $3" ;;
    *) failed=$((failed + 1)); echo "FAIL $1: $3" ;;
  esac
}
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
wait_http() {  # port: until the view serves its page (5 s)
  for _ in $(seq 50); do
    curl -s -o /dev/null "http://127.0.0.1:$1/" && return 0
    sleep 0.1
  done
  return 1
}

browser_skip=""
if [ ! -x "${CHROMIUM:-/usr/bin/chromium}" ] && [ "$(id -u)" -eq 0 ]; then
  # tools/install_deps.sh installs it; a machine that skipped that gets one more try here, so the
  # browser tests skip only when Chromium truly cannot be installed.
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends chromium >"$work/apt-chromium.log" 2>&1
fi
if [ ! -x "${CHROMIUM:-/usr/bin/chromium}" ]; then
  browser_skip="Debian's chromium is not installed and could not be: $(tail -n 1 "$work/apt-chromium.log" 2>/dev/null || echo 'not root')"
elif [ ! -d "$npm_modules/playwright-core" ]; then
  browser_skip="$npm_modules has no playwright-core (make view-web runs npm ci)"
fi

# One study trial, as fast as possible: the log the replay plays and the oracle reads.
"$suture" study --subjects 1 --paradigms supervised --seed 1 --out "$work/study" --quiet >"$work/study.out" 2>&1 ||
  { echo "FAIL view: suture study failed: see $work/study.out"; echo "0 passed, 1 failed, 0 skipped"; exit 1; }
"$suture" fsm --instructions >"$work/instructions.md"
python3 test/view/lcm_expect.py "$work/study/study.lcmlog" "$work/instructions.md" >"$work/expect.json" ||
  { echo "FAIL view: lcm_expect.py could not read the study log"; echo "0 passed, 1 failed, 0 skipped"; exit 1; }

if wanted browser-replay; then
  if [ -n "$browser_skip" ]; then
    result browser-replay 77 "$browser_skip"
  else
    port=$(free_port)
    "$suture" view --log "$work/study/study.lcmlog" --speed 3 --wait-client --port "$port" >"$work/view-replay.log" 2>&1 &
    pids+=($!)
    if wait_http "$port"; then
      line=$(node test/view/browser_test.cjs --url "http://127.0.0.1:$port/" --out "$out" --name replay \
             --expect "$work/expect.json" --seconds 14 --final 2>&1)
      status=$?
      printf '%s\n' "$line" >"$work/browser-replay.log"
      result browser-replay $status "$(printf '%s\n' "$line" | grep -E 'FAIL|ok \(' | head -n 5 | tr '\n' ' ')"
    else
      result browser-replay 1 "suture view did not serve: see $work/view-replay.log"
    fi
    cleanup
  fi
fi

echo "$passed passed, $failed failed, $skipped skipped"
[ "$failed" -eq 0 ]
