#!/usr/bin/env python3
"""Records loop/stats of a running `suture run` (its last_tick_ns, read..telemetry in wall time)
with the receive time, until SIGTERM; then writes [[t_s, last_tick_ns], ...] as JSON.
usage: loop_stats_probe.py URL OUT.json"""
import json
import select
import signal
import sys
import time

import lcm
from suture_msgs import loop_stats_t

url, out = sys.argv[1], sys.argv[2]
samples = []
running = True


def stop(*_):
    global running
    running = False


signal.signal(signal.SIGTERM, stop)
signal.signal(signal.SIGINT, stop)
bus = lcm.LCM(url)
bus.subscribe("loop/stats", lambda channel, data: samples.append((time.time(), loop_stats_t.decode(data).last_tick_ns)))
while running:
    if select.select([bus.fileno()], [], [], 0.1)[0]:
        bus.handle()
with open(out, "w") as f:
    json.dump(samples, f)
