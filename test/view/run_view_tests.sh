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

if wanted browser-live; then
  if [ -n "$browser_skip" ]; then
    result browser-live 77 "$browser_skip"
  else
    # A private multicast port: other tests on this host publish on the default one.
    url="udpm://239.255.76.67:$(( 7700 + RANDOM % 250 ))?ttl=0"
    port=$(free_port)
    rm -f "$work/expect-live.json"
    "$suture" view --lcm-url "$url" --port "$port" >"$work/view-live.log" 2>&1 &
    pids+=($!)
    if wait_http "$port"; then
      node test/view/browser_test.cjs --url "http://127.0.0.1:$port/" --out "$out" --name live \
        --expect "$work/expect-live.json" --seconds 30 --final >"$work/browser-live.log" 2>&1 &
      node_pid=$!
      sleep 1  # the page loads first; the FSM starts at rest either way
      "$suture" study --realtime --lcm-url "$url" --subjects 1 --paradigms supervised --seed 2 \
        --out "$work/live-study" --quiet >"$work/live-study.out" 2>&1
      study_status=$?
      python3 test/view/lcm_expect.py "$work/live-study/study.lcmlog" "$work/instructions.md" >"$work/expect-live.tmp" &&
        mv "$work/expect-live.tmp" "$work/expect-live.json"
      wait "$node_pid"
      status=$?
      [ "$study_status" -ne 0 ] && status=1 && echo "live: FAIL suture study --realtime exited $study_status" >>"$work/browser-live.log"
      result browser-live $status "$(grep -E 'FAIL|ok \(' "$work/browser-live.log" | head -n 5 | tr '\n' ' ')"
    else
      result browser-live 1 "suture view did not serve: see $work/view-live.log"
    fi
    cleanup
  fi
fi

if wanted ws-conformance; then
  if [ ! -d "$npm_modules/@foxglove/ws-protocol" ]; then
    result ws-conformance 77 "$npm_modules has no @foxglove/ws-protocol (make view-web runs npm ci)"
  else
    port=$(free_port)
    "$suture" view --log "$work/study/study.lcmlog" --speed 4 --wait-client --port "$port" >"$work/view-conformance.log" 2>&1 &
    pids+=($!)
    if wait_http "$port"; then
      line=$(node test/view/conformance_test.cjs --url "ws://127.0.0.1:$port" --seconds 12 2>&1)
      status=$?
      printf '%s\n' "$line" >"$work/conformance.log"
      result ws-conformance $status "$(printf '%s\n' "$line" | head -n 5 | tr '\n' ' ')"
    else
      result ws-conformance 1 "suture view did not serve: see $work/view-conformance.log"
    fi
    cleanup
  fi
fi

if wanted mcap-export; then
  if ! python3 -c 'import mcap, jsonschema' 2>/dev/null; then
    result mcap-export 77 "Python's mcap or jsonschema module is missing (tools/install_deps.sh: pip install mcap)"
  elif ! "$suture" export --mcap "$work/study/study.lcmlog" "$work/study.mcap" >"$work/export.log" 2>&1; then
    result mcap-export 1 "suture export failed: $(tail -n 1 "$work/export.log")"
  else
    line=$(python3 test/view/check_mcap.py "$work/study/study.lcmlog" "$work/study.mcap" "$work/instructions.md" 2>&1)
    status=$?
    printf '%s\n' "$line" >"$work/mcap.log"
    result mcap-export $status "$(printf '%s\n' "$line" | head -n 5 | tr '\n' ' ')"
  fi
fi

echo "$passed passed, $failed failed, $skipped skipped"
[ "$failed" -eq 0 ]
