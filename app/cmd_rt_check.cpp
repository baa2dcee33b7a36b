// `suture rt-check`: the wake-up latency of the project's own control loop against cyclictest's
// on this box, alternating in 1 s slices (app/rt_check.h; docs/deploy.md "rt-check").
#include <fcntl.h>
#include <sched.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "app/run_config.h"
#include "app/config_file.h"
#include "app/realtime.h"
#include "app/rt_check.h"
#include "core/loop/control_loop.h"
#include "hal/hal.h"
#include "hal/monotonic_clock.h"

extern char** environ;

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture rt-check [--period-us N] [--priority P] [--seconds S] [--cpu C] [--config FILE]\n"
    "                       [--histogram-us H] [--cyclictest PATH] [--out FILE]\n"
    "  Runs the project's control loop (core/loop, with the clock and the sleep of the real\n"
    "  backends and an empty controller) and cyclictest (rt-tests) in turn, in 1 s slices, never\n"
    "  both at once, each for S seconds in all (default 10), at the same period (default 1000 us),\n"
    "  SCHED_FIFO priority (default 80) and CPU (default: none), both with memory locked, and\n"
    "  prints both wake-up latency distributions (p50, p99, p99.9, max, us) and their ratio\n"
    "  project / cyclictest (the goal: at most 1.1 at p99). --config takes the period from\n"
    "  /loop/rate_hz and the priority and CPU from /loop/realtime; a flag given overrides them.\n"
    "  Latencies are binned per us up to H us (default 10000); --out writes the figures as JSON.\n"
    "  It says when the kernel is not PREEMPT_RT or the priority was refused, and what the\n"
    "  figures then mean. Exits 0 whether or not the goal is met (it measures); 1 when cyclictest\n"
    "  cannot run with the priority this process got.\n";

struct Options {
  long period_us = 1000;
  int priority = 80;
  int seconds = 10;
  int cpu = -1;
  long histogram_us = 10000;
  std::string cyclictest = "cyclictest";
  std::string out;
};

// A HAL whose clock and sleep are the real backends' (hal/monotonic_clock.h) and which does
// nothing else; its sleep records how late it woke.
struct LatencyBackend {
  LatencyHistogram* histogram = nullptr;
  uint64_t sequence = 0;
};
LatencyBackend* latency_backend(hal_backend* b) { return reinterpret_cast<LatencyBackend*>(b); }
int latency_read(hal_backend* b, hal_input_frame* in) {
  in->sequence = ++latency_backend(b)->sequence;
  in->timestamp_ns = monotonic_now_ns();
  return 0;
}
int latency_write(hal_backend*, const hal_output_frame*) { return 0; }
int64_t latency_now_ns(hal_backend*) { return monotonic_now_ns(); }
void latency_sleep_until(hal_backend* b, int64_t deadline_ns) {
  monotonic_sleep_until_ns(deadline_ns);
  latency_backend(b)->histogram->add_ns(monotonic_now_ns() - deadline_ns);
}
void latency_faults(hal_backend*, hal_fault_report* report) { std::memset(report, 0, sizeof *report); }
int latency_open(const void*, hal_backend**, hal_error*) { return -1; }  // built in place, never opened
void latency_close(hal_backend*) {}
void latency_capabilities(hal_backend*, hal_capabilities* caps) { std::memset(caps, 0, sizeof *caps); }
const hal_methods kLatencyMethods = {HAL_INTERFACE_VERSION, "rt-check",    latency_open,   latency_read,
                                     latency_write,         latency_now_ns, latency_sleep_until,
                                     latency_faults,        latency_close, latency_capabilities};

bool no_controller(void*, const hal_input_frame&, hal_output_frame&) { return true; }

struct LoopTotals {
  uint64_t ticks = 0, overruns = 0, wall_overruns = 0, faulted_slices = 0;
  int64_t worst_lateness_ns = 0;
};

void run_project_slice(ControlLoop& loop, LatencyBackend& backend, const Options& o, uint64_t ticks,
                       LoopTotals* totals) {
  LoopSettings settings;
  settings.rate_hz = 1e6 / static_cast<double>(o.period_us);
  settings.wall_clock_ns = monotonic_now_ns;
  LoopCallbacks callbacks;
  callbacks.controller = no_controller;
  const hal_handle handle{&kLatencyMethods, reinterpret_cast<hal_backend*>(&backend)};
  loop.start(handle, settings, callbacks);
  loop.run(ticks);
  const LoopStatistics& s = loop.statistics();
  totals->ticks += s.ticks;
  totals->overruns += s.overruns;
  totals->wall_overruns += s.wall_overruns;
  if (s.worst_lateness_ns > totals->worst_lateness_ns) totals->worst_lateness_ns = s.worst_lateness_ns;
  if (loop.faults() != 0) ++totals->faulted_slices;
}

// Runs cyclictest for `loops` periods and returns its stdout; false with *error if it could not
// run or failed.
bool run_cyclictest_slice(const Options& o, int priority, uint64_t loops, std::string* output, std::string* error) {
  std::vector<std::string> args = {o.cyclictest,
                                   "--quiet",
                                   "--threads=1",
                                   priority > 0 ? "--priority=" + std::to_string(priority) : "--policy=other",
                                   "--interval=" + std::to_string(o.period_us),
                                   "--loops=" + std::to_string(loops),
                                   "--histogram=" + std::to_string(o.histogram_us),
                                   "--mlockall",
                                   // cyclictest otherwise holds /dev/cpu_dma_latency at 0 while it
                                   // runs, which the controller does not: both are measured without.
                                   "--laptop"};
  if (o.cpu >= 0) args.push_back("--affinity=" + std::to_string(o.cpu));
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  int pipe_fds[2];
  if (pipe(pipe_fds) != 0) {
    *error = std::string("pipe: ") + std::strerror(errno);
    return false;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, pipe_fds[0]);
  posix_spawn_file_actions_addclose(&actions, pipe_fds[1]);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(pipe_fds[1]);
  if (spawned != 0) {
    close(pipe_fds[0]);
    *error = o.cyclictest + ": " + std::strerror(spawned) + " (Debian: apt-get install rt-tests)";
    return false;
  }
  output->clear();
  char buffer[65536];
  for (;;) {
    const ssize_t n = read(pipe_fds[0], buffer, sizeof buffer);
    if (n > 0) {
      output->append(buffer, static_cast<size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  close(pipe_fds[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    *error = o.cyclictest + " failed (status " + std::to_string(status) + "):\n" + *output;
    return false;
  }
  return true;
}

bool parse_long(const char* text, long low, long high, long* out) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text, &end, 10);
  if (errno || end == text || *end || v < low || v > high) return false;
  *out = v;
  return true;
}

struct Percentiles {
  int64_t p50, p99, p999, max;
  bool overflow;
};
Percentiles percentiles_of(const LatencyHistogram& h) {
  Percentiles p{};
  bool o1 = false, o2 = false, o3 = false;
  p.p50 = latency_percentile_us(h, 0.50, &o1);
  p.p99 = latency_percentile_us(h, 0.99, &o2);
  p.p999 = latency_percentile_us(h, 0.999, &o3);
  p.max = h.max_us;
  p.overflow = o1 || o2 || o3;
  return p;
}

double ratio_of(int64_t project, int64_t reference) {
  // A 0 us reference (a wake-up within the first microsecond) has no meaningful ratio.
  return reference > 0 ? static_cast<double>(project) / static_cast<double>(reference) : NAN;
}

}  // namespace

int rt_check_command(int argc, char** argv) {
  Options o;
  const char* config_path = nullptr;
  bool period_given = false, priority_given = false, cpu_given = false;
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    const bool has_value = i + 1 < argc;
    long v = 0;
    auto bad = [&](const char* what) {
      std::fprintf(stderr, "suture rt-check: %s: %s\n%s", a, what, kUsage);
      return 2;
    };
    if (!std::strcmp(a, "--help")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (!std::strcmp(a, "--period-us") && has_value) {
      if (!parse_long(argv[++i], 50, 1000000, &v)) return bad("expected an integer period of 50 to 1000000 us");
      o.period_us = v;
      period_given = true;
    } else if (!std::strcmp(a, "--priority") && has_value) {
      if (!parse_long(argv[++i], 1, 99, &v)) return bad("expected a SCHED_FIFO priority of 1 to 99");
      o.priority = static_cast<int>(v);
      priority_given = true;
    } else if (!std::strcmp(a, "--seconds") && has_value) {
      if (!parse_long(argv[++i], 1, 86400, &v)) return bad("expected whole seconds, 1 to 86400");
      o.seconds = static_cast<int>(v);
    } else if (!std::strcmp(a, "--cpu") && has_value) {
      if (!parse_long(argv[++i], -1, CPU_SETSIZE - 1, &v)) return bad("expected a CPU number (-1: none)");
      o.cpu = static_cast<int>(v);
      cpu_given = true;
    } else if (!std::strcmp(a, "--histogram-us") && has_value) {
      if (!parse_long(argv[++i], 100, 1000000, &v)) return bad("expected 100 to 1000000 bins");
      o.histogram_us = v;
    } else if (!std::strcmp(a, "--cyclictest") && has_value) {
      o.cyclictest = argv[++i];
    } else if (!std::strcmp(a, "--out") && has_value) {
      o.out = argv[++i];
    } else if (!std::strcmp(a, "--config") && has_value) {
      config_path = argv[++i];
    } else {
      return bad("unknown argument or missing value");
    }
  }
  if (config_path) {
    static RunConfig config;
    ConfigErrors errors;
    if (!load_config(config_path, &config, &errors)) {
      errors.print(stderr);
      return 1;
    }
    if (!period_given) o.period_us = std::lround(1e6 / config.loop.rate_hz);
    if (!priority_given) o.priority = config.loop.realtime.priority;
    if (!cpu_given) o.cpu = config.loop.realtime.cpu;
  }
  const uint64_t ticks_per_slice = static_cast<uint64_t>(std::llround(1e6 / static_cast<double>(o.period_us)));

  const KernelRealtime kernel = kernel_realtime();
  RealtimeConfig rt;
  rt.enabled = true;
  rt.priority = o.priority;
  rt.cpu = o.cpu;
  rt.lock_memory = true;
  const RealtimeReport got = enter_realtime(rt, stderr);
  // cyclictest gets what this process got: SCHED_FIFO at the priority, or SCHED_OTHER (-p 0).
  const int cyclictest_priority = got.fifo ? o.priority : 0;

  std::printf("suture rt-check: period %ld us, priority %d, CPU %s, %d s each side in alternating 1 s slices\n",
              o.period_us, o.priority, o.cpu >= 0 ? std::to_string(o.cpu).c_str() : "any", o.seconds);
  std::printf("  kernel: %s: %s\n", kernel.version.c_str(),
              kernel.preempt_rt ? "PREEMPT_RT"
                                : "NOT PREEMPT_RT: a high-priority thread can still wait for non-preemptible "
                                  "kernel sections, so both tails show this kernel, not a real-time box");
  std::printf("  scheduling: %s; memory %s; CPU %s\n",
              got.fifo ? "SCHED_FIFO granted"
                       : "SCHED_FIFO REFUSED: both sides run SCHED_OTHER and the figures are those of an "
                         "ordinary time-shared process, not of the real-time loop",
              got.memory_locked ? "locked" : "NOT locked (page faults may add to the tail)",
              o.cpu < 0 ? "not pinned" : got.pinned ? "pinned" : "NOT pinned (the CPU was refused)");
  std::fflush(stdout);

  LatencyHistogram project(static_cast<size_t>(o.histogram_us));
  LatencyHistogram reference(static_cast<size_t>(o.histogram_us));
  static LatencyBackend backend;
  backend.histogram = &project;
  static ControlLoop loop;
  LoopTotals totals;
  std::string output, error;
  bool reference_missing = false;
  for (int slice = 0; slice < o.seconds; ++slice) {
    run_project_slice(loop, backend, o, ticks_per_slice, &totals);
    if (reference_missing) continue;
    if (!run_cyclictest_slice(o, cyclictest_priority, ticks_per_slice, &output, &error)) {
      std::fprintf(stderr, "suture rt-check: %s\n", error.c_str());
      if (got.fifo) return 1;
      // rt-tests 2.4's cyclictest will not start without real-time permission even for
      // --policy=other; the project's figures alone still say what a time-shared loop gets.
      std::printf("  cyclictest could not run without real-time permission either: the project's figures alone\n");
      reference_missing = true;
      continue;
    }
    LatencyHistogram slice_histogram(static_cast<size_t>(o.histogram_us));
    if (!parse_cyclictest_histogram(output, &slice_histogram, &error)) {
      std::fprintf(stderr, "suture rt-check: %s\n", error.c_str());
      return 1;
    }
    reference.merge(slice_histogram);
  }

  const Percentiles p = percentiles_of(project), r = percentiles_of(reference);
  double ratio[4] = {ratio_of(p.p50, r.p50), ratio_of(p.p99, r.p99), ratio_of(p.p999, r.p999), ratio_of(p.max, r.max)};
  if (reference_missing) ratio[0] = ratio[1] = ratio[2] = ratio[3] = NAN;
  std::printf("\n  wake-up latency, us   %8s %8s %8s %8s  %s\n", "p50", "p99", "p99.9", "max", "samples");
  std::printf("  project (core/loop)   %8lld %8lld %8lld %8lld  %llu\n", static_cast<long long>(p.p50),
              static_cast<long long>(p.p99), static_cast<long long>(p.p999), static_cast<long long>(p.max),
              static_cast<unsigned long long>(project.total()));
  std::printf("  cyclictest            %8lld %8lld %8lld %8lld  %llu\n", static_cast<long long>(r.p50),
              static_cast<long long>(r.p99), static_cast<long long>(r.p999), static_cast<long long>(r.max),
              static_cast<unsigned long long>(reference.total()));
  std::printf("  ratio project/cyclic  %8.2f %8.2f %8.2f %8.2f\n", ratio[0], ratio[1], ratio[2], ratio[3]);
  if (p.overflow || r.overflow) {
    std::printf("  (a percentile at %ld is past the histogram: at least that many us)\n", o.histogram_us);
  }
  const bool goal_met = std::isfinite(ratio[1]) && ratio[1] <= 1.1;
  std::printf("  goal p99 ratio <= 1.1: %s\n", std::isfinite(ratio[1]) ? (goal_met ? "met" : "NOT met") : "no ratio");
  std::printf("  loop: %llu ticks, %llu overruns (worst %.0f us late), %llu on the wall clock, %llu of %d slices "
              "latched a fault\n",
              static_cast<unsigned long long>(totals.ticks), static_cast<unsigned long long>(totals.overruns),
              totals.worst_lateness_ns * 1e-3, static_cast<unsigned long long>(totals.wall_overruns),
              static_cast<unsigned long long>(totals.faulted_slices), o.seconds);

  if (!o.out.empty()) {
    nlohmann::json rows = nlohmann::json::array();
    const char* names[4] = {"wakeup_latency_p50", "wakeup_latency_p99", "wakeup_latency_p99_9", "wakeup_latency_max"};
    const int64_t pv[4] = {p.p50, p.p99, p.p999, p.max}, rv[4] = {r.p50, r.p99, r.p999, r.max};
    for (int k = 0; k < 4; ++k) {
      nlohmann::json row;
      row["name"] = names[k];
      row["unit"] = "us";
      row["value"] = pv[k];
      row["reference"] = "cyclictest";
      row["reference_value"] = reference_missing ? nlohmann::json(nullptr) : nlohmann::json(rv[k]);
      row["ratio"] = std::isfinite(ratio[k]) ? nlohmann::json(ratio[k]) : nlohmann::json(nullptr);
      row["period_us"] = o.period_us;
      row["priority"] = o.priority;
      row["cpu"] = o.cpu;
      row["seconds_each"] = o.seconds;
      row["samples"] = project.total();
      row["reference_samples"] = reference.total();
      row["sched_fifo"] = got.fifo;
      row["preempt_rt"] = kernel.preempt_rt;
      row["kernel"] = kernel.version;
      rows.push_back(row);
    }
    std::ofstream out(o.out);
    out << rows.dump(2) << "\n";
    if (!out) {
      std::fprintf(stderr, "suture rt-check: cannot write %s\n", o.out.c_str());
      return 1;
    }
    std::printf("  wrote %s\n", o.out.c_str());
  }
  return 0;
}

}  // namespace suture::app
