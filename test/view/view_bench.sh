#!/usr/bin/env bash
# The view's measurements (docs/view.md, "Measurements"), in wall time, in one run of the
# controller: `suture run` at 1 kHz paced to the wall clock (config/default.json with /sim/realtime
# on) publishes every arm's state each tick on a private multicast port, and
#   A1 [2, 10) s   no view                  the controller's tick (loop/stats last_tick_ns)
#   B1 [20, 30) s  suture view + the page   tick; the bridge's CPU; publish-to-render latency
#   A2 [32, 40) s  no view                  tick
#   B2 [50, 60) s  suture view + the page   tick; CPU; latency
#   C  [62, 68) s  suture view, no client   the bridge's CPU with nothing to send
# The view and Chromium start 10 s before a B window (2 s before C): a browser's start on a
# loaded 2-core machine takes seconds, and the window measures the steady state.
# Prints the figures and writes them to BUILD/view-bench/figures.json.
# usage: test/view/view_bench.sh [BUILD]
set -uo pipefail
build=${1:-build}
suture=$build/bin/suture
work=$build/view-bench
mkdir -p "$work"
export NODE_PATH=$build/view/npm/node_modules
export PYTHONPATH=$build/gen/python${PYTHONPATH:+:$PYTHONPATH}
url="udpm://239.255.76.67:$(( 7700 + RANDOM % 250 ))?ttl=0"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; wait "$p" 2>/dev/null; done; pids=(); }
trap cleanup EXIT
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
cpu_ticks() { awk '{ print $14 + $15 }' "/proc/$1/stat"; }
hz=$(getconf CLK_TCK)

# default.json, paced to the wall clock, its URDFs by absolute path (the copy lives in $work).
python3 - "$work/run.json" <<'EOF'
import json, os, sys
c = json.load(open("config/default.json"))
c["sim"]["realtime"] = True
for arm in c["arms"].values():
    arm["urdf"] = os.path.abspath(os.path.join("config", arm["urdf"]))
json.dump(c, open(sys.argv[1], "w"), indent=1)
EOF

python3 test/view/loop_stats_probe.py "$url" "$work/loop_stats.json" &
probe=$!
"$suture" run --config "$work/run.json" --lcm-url "$url" --duration 70 >"$work/run.log" 2>&1 &
run=$!
t0=$(date +%s.%N)
at() { python3 -c "import time; time.sleep(max(0, $t0 + $1 - time.time()))"; }

view_window() {  # name start end with_page: the view from start-2 to end; CPU over [start, end)
  local name=$1 start=$2 end=$3 with_page=$4 port
  port=$(free_port)
  at $(( start - (with_page == 1 ? 10 : 2) ))
  "$suture" view --lcm-url "$url" --port "$port" >"$work/view-$name.log" 2>&1 &
  local view=$!
  pids+=($view)
  local page=""
  if [ "$with_page" = 1 ]; then
    sleep 0.3
    node test/view/bench_page.cjs --url "http://127.0.0.1:$port/" --from "$(python3 -c "print($t0 + $start)")" --until "$(python3 -c "print($t0 + $end)")" --out "$work/page-$name.json" \
      >"$work/page-$name.log" 2>&1 &
    page=$!
  fi
  at "$start"
  local c0 w0 c1 w1
  c0=$(cpu_ticks "$view"); w0=$(date +%s.%N)
  at "$end"
  c1=$(cpu_ticks "$view"); w1=$(date +%s.%N)
  echo "$name $(python3 -c "print(round(100.0 * ($c1 - $c0) / $hz / ($w1 - $w0), 2))")" >>"$work/cpu.txt"
  [ -n "$page" ] && wait "$page"
  kill -INT "$view"; wait "$view" 2>/dev/null
  pids=()
}
rm -f "$work/cpu.txt" "$work"/page-*.json
view_window B1 20 30 1
view_window B2 50 60 1
view_window C 62 68 0
wait "$run"
kill "$probe"; wait "$probe"

python3 - "$work" "$t0" <<'EOF'
import json, os, statistics, sys
work, t0 = sys.argv[1], float(sys.argv[2])
ticks = json.load(open(os.path.join(work, "loop_stats.json")))
def segment(a, b):
    return [ns / 1000.0 for t, ns in ticks if a <= t - t0 < b]
seg = {name: segment(a, b) for name, (a, b) in
       {"A1": (2, 10), "B1": (20, 30), "A2": (32, 40), "B2": (50, 60)}.items()}
med = {k: statistics.median(v) if v else float("nan") for k, v in seg.items()}
without = statistics.median(seg["A1"] + seg["A2"])
with_view = statistics.median(seg["B1"] + seg["B2"])
cpu = dict(line.split() for line in open(os.path.join(work, "cpu.txt")))
lat_pub, lat_bridge, renders, seconds = [], [], 0, 0.0
for name in ("B1", "B2"):
    p = os.path.join(work, f"page-{name}.json")
    if os.path.exists(p):
        r = json.load(open(p))
        lat_pub += r["latency"]["publishMs"]
        lat_bridge += r["latency"]["bridgeMs"]
        renders += r["renders"]
        seconds += r["seconds"]
def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))] if v else float("nan")
figures = {
    "tick_median_us_without_view": round(without, 2),
    "tick_median_us_with_view": round(with_view, 2),
    "tick_change_percent": round(100.0 * (with_view - without) / without, 2),
    "tick_median_us_segments": {k: round(v, 2) for k, v in med.items()},
    "tick_samples": {k: len(v) for k, v in seg.items()},
    "bridge_cpu_percent_with_page": [float(cpu.get("B1", "nan")), float(cpu.get("B2", "nan"))],
    "bridge_cpu_percent_no_client": float(cpu.get("C", "nan")),
    "publish_to_render_ms": {"samples": len(lat_pub), "p50": round(pct(lat_pub, 0.5), 2),
                             "p95": round(pct(lat_pub, 0.95), 2), "p99": round(pct(lat_pub, 0.99), 2)},
    "bridge_to_render_ms": {"p50": round(pct(lat_bridge, 0.5), 2), "p95": round(pct(lat_bridge, 0.95), 2)},
    "page_fps": round(renders / seconds, 1) if seconds else float("nan"),
    "load_average": os.getloadavg(),
}
json.dump(figures, open(os.path.join(work, "figures.json"), "w"), indent=1)
print("view bench (wall time, suture run at 1 kHz, %d loop/stats samples)" % len(ticks))
print("  controller tick median: %.2f us without the view, %.2f us with it (%+.2f %%; segments %s)" % (
    without, with_view, figures["tick_change_percent"], figures["tick_median_us_segments"]))
print("  bridge CPU at 1 kHz input: %s %% of one core with the page, %.2f %% with no client" % (
    figures["bridge_cpu_percent_with_page"], figures["bridge_cpu_percent_no_client"]))
print("  publish-to-render: p50 %.2f ms, p95 %.2f ms, p99 %.2f ms over %d renders (page %.1f fps)" % (
    figures["publish_to_render_ms"]["p50"], figures["publish_to_render_ms"]["p95"],
    figures["publish_to_render_ms"]["p99"], len(lat_pub), figures["page_fps"]))
print("  bridge-to-render: p50 %.2f ms, p95 %.2f ms; load average %s" % (
    figures["bridge_to_render_ms"]["p50"], figures["bridge_to_render_ms"]["p95"], figures["load_average"]))
EOF
