// The loop against a scripted fake backend whose clock the test controls.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/loop/control_loop.h"
#include "test/support/alloc_counter.h"

using namespace suture;

namespace {

// The wall clock the loop reads through LoopSettings::wall_clock_ns: a read of the fake backend
// moves it by extra_wall_read_ns, the way a slow tick on a simulated HAL spends real time while
// the HAL clock stands still.
int64_t g_wall_ns = 0;
int64_t fake_wall_clock() { return g_wall_ns; }

struct FakeBackend {
  int64_t now = 0;
  int64_t extra_wall_read_ns = 0;
  uint64_t sequence = 0;
  int64_t extra_read_ns = 0;      // simulated time a read takes (an overrun when large)
  int fail_read_at = -1;          // read index that fails
  uint64_t reads = 0;
  std::vector<hal_output_frame> written;
  std::vector<int64_t> sleeps;
};

FakeBackend* fake(hal_backend* b) { return reinterpret_cast<FakeBackend*>(b); }

int fake_read(hal_backend* b, hal_input_frame* in) {
  FakeBackend* f = fake(b);
  f->now += f->extra_read_ns;
  g_wall_ns += f->extra_wall_read_ns;
  in->sequence = ++f->sequence;
  in->timestamp_ns = f->now;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    in->arm[a].present = 1;
    in->arm[a].axis_count = 7;
    for (int i = 0; i < HAL_MAX_AXES; ++i) in->arm[a].position[i] = 0.1 * i + a;
  }
  return static_cast<int64_t>(f->reads++) == f->fail_read_at ? -1 : 0;
}
int fake_write(hal_backend* b, const hal_output_frame* out) {
  if (fake(b)->written.size() < fake(b)->written.capacity()) fake(b)->written.push_back(*out);
  return 0;
}
int64_t fake_now(hal_backend* b) { return fake(b)->now; }
void fake_sleep(hal_backend* b, int64_t deadline) {
  FakeBackend* f = fake(b);
  if (f->sleeps.size() < f->sleeps.capacity()) f->sleeps.push_back(deadline);
  if (deadline > f->now) f->now = deadline;
}
void fake_faults(hal_backend*, hal_fault_report* r) { *r = hal_fault_report{}; }
void fake_close(hal_backend*) {}

const hal_methods kFakeMethods = {HAL_INTERFACE_VERSION_MIN, "fake", nullptr, fake_read, fake_write,
                                  fake_now, fake_sleep, fake_faults, fake_close,
                                  nullptr};  // a version-1 table: no capabilities

struct Counting {
  int calls = 0;
  bool healthy = true;
};

bool effort_controller(void* ctx, const hal_input_frame& in, hal_output_frame& out) {
  Counting* c = static_cast<Counting*>(ctx);
  ++c->calls;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    out.arm[a].mode = HAL_MODE_EFFORT;
    out.arm[a].amplifier_enable = 1;
    out.arm[a].effort[0] = 1.0 + static_cast<double>(in.sequence);
  }
  return c->healthy;
}

struct Fixture {
  FakeBackend backend;
  Counting counting;
  ControlLoop loop;
  Fixture(int ticks, LoopSettings settings = LoopSettings{}) {
    backend.written.reserve(ticks);
    backend.sleeps.reserve(ticks);
    hal_handle h{&kFakeMethods, reinterpret_cast<hal_backend*>(&backend)};
    LoopCallbacks cb;
    cb.context = &counting;
    cb.controller = effort_controller;
    EXPECT_TRUE(loop.start(h, settings, cb));
  }
};

}  // namespace

TEST(ControlLoop, SleepsToAbsoluteDeadlinesOnePeriodApart) {
  Fixture f(100);
  f.loop.run(100);
  ASSERT_EQ(f.backend.sleeps.size(), 100u);
  for (size_t i = 0; i < f.backend.sleeps.size(); ++i) {
    EXPECT_EQ(f.backend.sleeps[i], static_cast<int64_t>(i + 1) * 1000000) << i;
  }
  EXPECT_EQ(f.loop.statistics().ticks, 100u);
  EXPECT_EQ(f.loop.statistics().overruns, 0u);
  EXPECT_EQ(f.counting.calls, 100);
  EXPECT_EQ(f.backend.written.back().arm[0].effort[0], 101.0);
  EXPECT_EQ(f.backend.written.back().sequence, 100u);
}

TEST(ControlLoop, ConfiguredRateSetsThePeriod) {
  LoopSettings s;
  s.rate_hz = 200.0;
  Fixture f(3, s);
  f.loop.run(3);
  EXPECT_EQ(f.loop.period_ns(), 5000000);
  EXPECT_EQ(f.backend.sleeps[2], 15000000);
}

TEST(ControlLoop, CountsAnOverrunRecordsItsLatenessAndRephases) {
  Fixture f(10);
  f.loop.run(3);
  f.backend.extra_read_ns = 2500000;  // this tick ends 2.5 ms after its start, 1.5 ms late
  f.loop.step();
  f.backend.extra_read_ns = 0;
  f.loop.run(2);
  const LoopStatistics& s = f.loop.statistics();
  EXPECT_EQ(s.overruns, 1u);
  EXPECT_EQ(s.last_overrun_tick, 4u);
  EXPECT_EQ(s.worst_lateness_ns, 1500000);
  EXPECT_EQ(s.consecutive_overruns, 0u);
  // Deadlines 1,2,3 ms; the 4th tick started at 3 ms and ended at 5.5 ms: next grid point 6 ms.
  EXPECT_EQ(f.backend.sleeps[3], 6000000);
  EXPECT_EQ(f.backend.sleeps[4], 7000000);
  EXPECT_EQ(f.loop.faults(), 0u);
}

TEST(ControlLoop, TooManyConsecutiveOverrunsLatchAFaultAndTheSafeState) {
  LoopSettings s;
  s.max_consecutive_overruns = 3;
  Fixture f(20, s);
  f.backend.extra_read_ns = 1500000;
  f.loop.run(4);
  EXPECT_EQ(f.loop.statistics().consecutive_overruns, 4u);
  EXPECT_EQ(f.loop.faults(), static_cast<uint32_t>(LoopFault::kOverruns));
  EXPECT_EQ(f.backend.written[3].arm[0].mode, HAL_MODE_EFFORT);  // the fault is seen after tick 4
  f.backend.extra_read_ns = 0;
  f.loop.run(2);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    EXPECT_EQ(f.backend.written[4].arm[a].mode, HAL_MODE_DISABLED);
    EXPECT_EQ(f.backend.written[4].arm[a].amplifier_enable, 0);
    EXPECT_EQ(f.backend.written[4].arm[a].effort[0], 0.0);
  }
  EXPECT_EQ(f.loop.faults(), static_cast<uint32_t>(LoopFault::kOverruns));  // latched
}

TEST(ControlLoop, AFailedReadPutsTheRobotInTheSafeStateThatSameTick) {
  Fixture f(10);
  f.backend.fail_read_at = 2;
  f.loop.run(5);
  EXPECT_EQ(f.backend.written[1].arm[2].mode, HAL_MODE_EFFORT);
  EXPECT_EQ(f.backend.written[2].arm[2].mode, HAL_MODE_DISABLED);
  EXPECT_EQ(f.backend.written[4].arm[2].mode, HAL_MODE_DISABLED);
  EXPECT_EQ(f.counting.calls, 2);
  EXPECT_EQ(f.loop.statistics().read_failures, 1u);
  EXPECT_TRUE(f.loop.faults() & static_cast<uint32_t>(LoopFault::kReadFailed));
}

TEST(ControlLoop, AControllerFaultLatchesTheSafeState) {
  Fixture f(10);
  f.loop.run(2);
  f.counting.healthy = false;
  f.loop.run(1);
  f.counting.healthy = true;
  f.loop.run(2);
  EXPECT_EQ(f.backend.written[2].arm[0].mode, HAL_MODE_DISABLED);
  EXPECT_EQ(f.backend.written[4].arm[0].mode, HAL_MODE_DISABLED);
  EXPECT_EQ(f.counting.calls, 3);
}

TEST(ControlLoop, WatchdogKickTogglesEveryTick) {
  Fixture f(6);
  f.loop.run(6);
  for (size_t i = 1; i < f.backend.written.size(); ++i) {
    EXPECT_NE(f.backend.written[i].watchdog_kick, f.backend.written[i - 1].watchdog_kick);
  }
}

TEST(ControlLoop, RejectsANonPositiveRate) {
  FakeBackend b;
  ControlLoop loop;
  LoopSettings s;
  s.rate_hz = 0.0;
  LoopCallbacks cb;
  cb.controller = effort_controller;
  EXPECT_FALSE(loop.start(hal_handle{&kFakeMethods, reinterpret_cast<hal_backend*>(&b)}, s, cb));
}

TEST(ControlLoop, AllocatesNothingAfterStart) {
  if (!test_support::allocation_counting_active()) GTEST_SKIP() << "sanitizer build owns malloc";
  LoopSettings settings;
  settings.wall_clock_ns = fake_wall_clock;
  Fixture f(5000, settings);
  f.backend.extra_wall_read_ns = 1500000;  // every tick a wall overrun: its accounting runs too
  const test_support::AllocationScope scope;
  f.loop.run(5000);
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_EQ(f.loop.statistics().ticks, 5000u);
  EXPECT_EQ(f.loop.statistics().wall_overruns, 5000u);
}

// The case: under a message flood the simulated HAL's clock kept its pace (no overrun)
// while one tick took 5.1 ms of wall time at 1 kHz.
TEST(ControlLoop, ASlowTickOnAFrozenHalClockIsAWallClockOverrun) {
  LoopSettings settings;
  settings.wall_clock_ns = fake_wall_clock;
  Fixture f(10, settings);
  f.backend.extra_wall_read_ns = 200000;  // 0.2 ms per tick: within the 1 ms period
  f.loop.run(3);
  f.backend.extra_wall_read_ns = 5100000;
  f.loop.step();
  f.backend.extra_wall_read_ns = 999999;  // just inside
  f.loop.step();
  f.backend.extra_wall_read_ns = 1000001;  // just past
  f.loop.step();
  const LoopStatistics& s = f.loop.statistics();
  EXPECT_EQ(s.overruns, 0u);  // the HAL clock never saw it
  EXPECT_EQ(s.wall_overruns, 2u);
  EXPECT_EQ(s.worst_wall_lateness_ns, 4100000);
  EXPECT_EQ(s.last_wall_overrun_tick, 6u);
  EXPECT_EQ(s.worst_tick_ns, 5100000);
  EXPECT_EQ(s.last_tick_ns, 1000001);
  EXPECT_EQ(f.loop.faults(), 0u);  // reported, not a fault
}

// The telemetry hook's own time is part of the tick: a hook that takes 3 ms is a wall overrun,
// seen by the next tick's hook.
TEST(ControlLoop, TheTelemetryHookCountsInTheWallTick) {
  struct Seen {
    std::vector<uint64_t> wall_overruns;
  };
  static Seen seen;
  seen.wall_overruns.clear();
  seen.wall_overruns.reserve(4);
  FakeBackend backend;
  Counting counting;
  ControlLoop loop;
  LoopSettings settings;
  settings.wall_clock_ns = fake_wall_clock;
  LoopCallbacks cb;
  cb.context = &counting;
  cb.controller = effort_controller;
  cb.telemetry = [](void*, const hal_input_frame& in, const hal_output_frame&, const LoopStatistics& stats, uint32_t) {
    seen.wall_overruns.push_back(stats.wall_overruns);
    if (in.sequence == 2) g_wall_ns += 3000000;
  };
  ASSERT_TRUE(loop.start(hal_handle{&kFakeMethods, reinterpret_cast<hal_backend*>(&backend)}, settings, cb));
  loop.run(3);
  EXPECT_EQ(loop.statistics().wall_overruns, 1u);
  EXPECT_EQ(loop.statistics().worst_wall_lateness_ns, 2000000);
  EXPECT_EQ(seen.wall_overruns, (std::vector<uint64_t>{0, 0, 1}));
}

TEST(ControlLoop, WithoutAWallClockNoWallAccounting) {
  Fixture f(3);
  f.backend.extra_wall_read_ns = 5000000;
  f.loop.run(3);
  EXPECT_EQ(f.loop.statistics().wall_overruns, 0u);
  EXPECT_EQ(f.loop.statistics().worst_tick_ns, 0);
}

// ---- the backend's fault report: read every tick, handed to the controller before it runs ----
namespace {

struct ReportingBackend {
  FakeBackend fake;
  uint32_t active_from_read = 0;  // the bits faults() reports, as a function of the read count
  uint64_t fault_calls = 0;
};

void reporting_faults(hal_backend* b, hal_fault_report* r) {
  ReportingBackend* rb = reinterpret_cast<ReportingBackend*>(b);
  ++rb->fault_calls;
  *r = hal_fault_report{};
  r->active = rb->fake.reads >= 3 ? rb->active_from_read : 0u;  // from the third read on
  r->latched = r->active;
}

const hal_methods kReportingMethods = {HAL_INTERFACE_VERSION_MIN, "reporting", nullptr, fake_read, fake_write,
                                       fake_now, fake_sleep, reporting_faults, fake_close,
                                       nullptr};  // a version-1 table: no capabilities

struct FaultSeer {
  uint32_t handed = 0;                // what the hook got this tick
  std::vector<uint32_t> seen_by_controller;
};

void see_hal_faults(void* ctx, const hal_fault_report& report) { static_cast<FaultSeer*>(ctx)->handed = report.active; }

bool recording_controller(void* ctx, const hal_input_frame&, hal_output_frame& out) {
  FaultSeer* s = static_cast<FaultSeer*>(ctx);
  if (s->seen_by_controller.size() < s->seen_by_controller.capacity()) s->seen_by_controller.push_back(s->handed);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) out.arm[a].mode = HAL_MODE_EFFORT;
  return true;
}

}  // namespace

TEST(ControlLoop, ReadsTheBackendsFaultsEveryTickAndHandsThemToTheControllerFirst) {
  ReportingBackend backend;
  backend.active_from_read = HAL_FAULT_COMMUNICATION | HAL_FAULT_PROTOCOL;
  backend.fake.written.reserve(8);
  backend.fake.sleeps.reserve(8);
  FaultSeer seer;
  seer.seen_by_controller.reserve(8);
  LoopCallbacks cb;
  cb.context = &seer;
  cb.controller = recording_controller;
  cb.hal_faults = see_hal_faults;
  ControlLoop loop;
  ASSERT_TRUE(loop.start(hal_handle{&kReportingMethods, reinterpret_cast<hal_backend*>(&backend)}, LoopSettings{}, cb));
  uint64_t allocations = 0;
  for (int k = 0; k < 5; ++k) {
    const test_support::AllocationScope scope;
    loop.step();
    allocations += scope.allocations();
  }
  EXPECT_EQ(backend.fault_calls, 5u);
  // Reads 1 and 2 are clean; the report after read 3 is in the controller's tick 3.
  const std::vector<uint32_t> expected = {0u, 0u, backend.active_from_read, backend.active_from_read,
                                          backend.active_from_read};
  EXPECT_EQ(seer.seen_by_controller, expected);
  EXPECT_EQ(loop.hal_faults().active, backend.active_from_read);
  // The loop itself does not act on them: that is the controller's decision.
  EXPECT_EQ(loop.faults(), 0u);
  if (test_support::allocation_counting_active()) {
    EXPECT_EQ(allocations, 0u);
  }
}

// Period statistics (the dVRK's manner): the wall clock is scripted per tick, a compute time in
// the read and a gap in the sleep, so the period and compute samples are known exactly; the
// loop's windowed mean, sd, min and max must equal a two-pass computation over the same samples.
namespace {
std::vector<int64_t> g_compute_ns, g_gap_ns;
size_t g_scripted_read = 0, g_scripted_sleep = 0;
int scripted_read(hal_backend* b, hal_input_frame* in) {
  g_wall_ns += g_compute_ns[g_scripted_read++ % g_compute_ns.size()];
  return fake_read(b, in);
}
void scripted_sleep(hal_backend* b, int64_t deadline) {
  g_wall_ns += g_gap_ns[g_scripted_sleep++ % g_gap_ns.size()];
  fake_sleep(b, deadline);
}
const hal_methods kScriptedMethods = {HAL_INTERFACE_VERSION_MIN, "scripted", nullptr, scripted_read, fake_write,
                                      fake_now, scripted_sleep, fake_faults, fake_close, nullptr};

IntervalStatistics two_pass(const std::vector<int64_t>& v) {
  long double sum = 0;
  for (int64_t x : v) sum += x;
  const long double mean = sum / v.size();
  long double sq = 0;
  for (int64_t x : v) sq += (x - mean) * (x - mean);
  IntervalStatistics r;
  r.mean_ns = static_cast<double>(mean);
  r.sd_ns = static_cast<double>(std::sqrt(sq / v.size()));
  r.min_ns = *std::min_element(v.begin(), v.end());
  r.max_ns = *std::max_element(v.begin(), v.end());
  r.samples = static_cast<uint32_t>(v.size());
  return r;
}
}  // namespace

TEST(ControlLoop, PeriodStatisticsOverAWindowEqualATwoPassComputationOverTheSameSamples) {
  // 667 us of work and gap on average at 1.5 kHz, with a spread and one outlier.
  uint64_t state = 12345;
  g_compute_ns.clear();
  g_gap_ns.clear();
  for (int k = 0; k < 3000; ++k) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    g_compute_ns.push_back(150000 + static_cast<int64_t>((state >> 33) % 100000));
    g_gap_ns.push_back(500000 + static_cast<int64_t>((state >> 13) % 40000) - 20000 + (k == 1700 ? 900000 : 0));
  }
  g_scripted_read = g_scripted_sleep = 0;
  g_wall_ns = 0;
  FakeBackend backend;
  Counting counting;
  ControlLoop loop;
  LoopSettings settings;
  settings.rate_hz = 1500.0;
  settings.wall_clock_ns = fake_wall_clock;
  LoopCallbacks cb;
  cb.context = &counting;
  cb.controller = effort_controller;
  ASSERT_TRUE(loop.start(hal_handle{&kScriptedMethods, reinterpret_cast<hal_backend*>(&backend)}, settings, cb));
  loop.run(1499);
  EXPECT_EQ(loop.statistics().windows, 0u) << "a window is 1500 ticks (one second at 1.5 kHz)";
  loop.run(1);
  ASSERT_EQ(loop.statistics().windows, 1u);
  EXPECT_EQ(loop.statistics().compute.samples, 1500u);
  EXPECT_EQ(loop.statistics().period.samples, 1499u) << "the first tick has no period before it";
  const test_support::AllocationScope scope;
  loop.run(1500);  // ticks 1501..3000: the second window
  if (test_support::allocation_counting_active()) {
    EXPECT_EQ(scope.allocations(), 0u);
  }
  const LoopStatistics& s = loop.statistics();
  ASSERT_EQ(s.windows, 2u);
  // The second window: ticks 1501..3000 (indices 1500..2999). A tick's compute time is its read's
  // scripted work; the period before tick k+1 is tick k's work plus its sleep's gap.
  std::vector<int64_t> compute(g_compute_ns.begin() + 1500, g_compute_ns.begin() + 3000), period;
  for (int k = 1500; k < 3000; ++k) period.push_back(g_compute_ns[k - 1] + g_gap_ns[k - 1]);
  const IntervalStatistics want_compute = two_pass(compute), want_period = two_pass(period);
  EXPECT_EQ(s.compute.samples, 1500u);
  EXPECT_EQ(s.period.samples, 1500u);
  EXPECT_NEAR(s.compute.mean_ns, want_compute.mean_ns, 1e-6);
  EXPECT_NEAR(s.compute.sd_ns, want_compute.sd_ns, 1e-6);
  EXPECT_EQ(s.compute.min_ns, want_compute.min_ns);
  EXPECT_EQ(s.compute.max_ns, want_compute.max_ns);
  EXPECT_NEAR(s.period.mean_ns, want_period.mean_ns, 1e-6);
  EXPECT_NEAR(s.period.sd_ns, want_period.sd_ns, 1e-6);
  EXPECT_EQ(s.period.min_ns, want_period.min_ns);
  EXPECT_EQ(s.period.max_ns, want_period.max_ns);
  EXPECT_EQ(s.period.max_ns, g_compute_ns[1700] + g_gap_ns[1700]) << "the outlier is the maximum";
}
