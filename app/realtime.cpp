#include "app/realtime.h"
#include "app/run_config.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <cerrno>
#include <cstring>

#include "hal/monotonic_clock.h"

namespace suture::app {
namespace {

// Touch a stack region once so the loop never page-faults on it.
__attribute__((noinline)) void prefault_stack() {
  constexpr size_t kBytes = 256 * 1024;
  unsigned char stack[kBytes];
  for (size_t i = 0; i < kBytes; i += 4096) stack[i] = 0;
  asm volatile("" : : "r"(stack) : "memory");  // keep the writes
}

}  // namespace

RealtimeReport enter_realtime(const RealtimeConfig& config, std::FILE* warnings) {
  RealtimeReport report;
  if (!config.enabled) return report;
  if (config.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      report.memory_locked = true;
      prefault_stack();
    } else {
      std::fprintf(warnings, "suture: warning: mlockall failed (%s); memory may page\n", std::strerror(errno));
    }
  }
  sched_param param{};
  param.sched_priority = config.priority;
  const int fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  if (fifo == 0) {
    report.fifo = true;
  } else {
    std::fprintf(warnings, "suture: warning: SCHED_FIFO priority %d not permitted (%s); running SCHED_OTHER\n",
                 config.priority, std::strerror(fifo));
  }
  if (config.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(config.cpu, &set);
    const int pinned = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (pinned == 0) {
      report.pinned = true;
    } else {
      std::fprintf(warnings, "suture: warning: cannot pin the loop to CPU %d (%s)\n", config.cpu, std::strerror(pinned));
    }
  }
  return report;
}

LoopSettings loop_settings_from(const RunConfig& config) {
  LoopSettings settings;
  settings.rate_hz = config.loop.rate_hz;
  settings.max_consecutive_overruns = static_cast<uint32_t>(config.loop.max_consecutive_overruns);
  settings.wall_clock_ns = monotonic_now_ns;
  return settings;
}

}  // namespace suture::app
