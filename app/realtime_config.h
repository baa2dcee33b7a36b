// The process's real-time settings (SCHED_FIFO, CPU affinity, locked memory): the app's, not the
// core's (the core never makes a system call). A section of the run's file at /loop/realtime.
#pragma once

#include "core/config/config.h"

namespace suture {

// The loop thread's real-time settings, /loop/realtime/... (app/realtime.h applies them).
struct RealtimeConfig {
  bool enabled = false;       // SCHED_FIFO etc. only when true
  int priority = 80;          // SCHED_FIFO priority, 1..99
  int cpu = -1;               // CPU to pin the loop thread to; -1 = no affinity
  bool lock_memory = true;    // mlockall() before the loop starts
};

// The section's rows (paths below its prefix; app/run_config.cpp binds it).
ConfigRows<RealtimeConfig> realtime_config_rows();

}  // namespace suture
