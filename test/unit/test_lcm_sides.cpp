// The two sides of a split run in one test process, each on its own simulated HAL and control
// loop, over udpm on a port of their own, stepped in turn: the ticks of both sides allocate
// nothing (their receive threads and telemetry workers are other threads), the slave starts
// once both masters are heard from and holds when a master's state is withheld.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include "app/backends.h"
#include "app/master_side.h"
#include "app/slave_side.h"
#include "core/assist/assist_config.h"
#include "core/config/config.h"
#include "test/support/alloc_counter.h"

using namespace suture;
using namespace suture::app;

namespace {

struct Sides {
  Config config, master_config, slave_config;
  ArmSet master_arms, slave_arms;
  AssistSettings settings;
  AssistController assist;
  msgs::Bus bus;
  OpenedBackend master_hal, slave_hal;
  msgs::Telemetry master_js, slave_js;
  msgs::AssistTelemetry master_tm, slave_tm;
  MasterSide master;
  SlaveSide slave;
  msgs::BusThread receiver;
  ControlLoop master_loop, slave_loop;

  ~Sides() {
    receiver.stop();
    master_js.stop_worker();
    slave_js.stop_worker();
    master_tm.stop_worker();
    slave_tm.stop_worker();
    close_backend(master_hal);
    close_backend(slave_hal);
  }

  bool open(std::string* error) {
    ConfigErrors errors;
    if (!load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors)) {
      *error = errors.messages.empty() ? "config" : errors.messages[0];
      return false;
    }
    const std::string url = "udpm://239.255.76.67:" + std::to_string(23000 + getpid() % 20000) + "?ttl=0";
    if (!msgs::check_lcm_url(url.c_str(), 500).ok) {
      *error = "udpm unusable on " + url + " (multicast route; see docs/lcm.md)";
      return false;
    }
    master_config = slave_config = config;
    master_config.arms[HAL_ARM_PSM1].present = master_config.arms[HAL_ARM_PSM2].present = false;
    master_config.sim.world = false;
    slave_config.arms[HAL_ARM_MTMR].present = slave_config.arms[HAL_ARM_MTML].present = false;
    const double dt = 1.0 / config.loop.rate_hz;
    if (!load_arm_set(master_config, &master_arms, error) || !load_arm_set(config, &slave_arms, error) ||
        !assist_settings_from(config, &settings, error) || !assist_init(assist, &slave_arms, settings, dt, error) ||
        !bus.open(url.c_str(), error) || !open_backend(master_config, &master_hal, error) ||
        !open_backend(slave_config, &slave_hal, error)) {
      return false;
    }
    msgs::TelemetrySettings js;
    js.deferred = true;
    js.decimation = 1;
    js.queue_depth = 4096;
    msgs::AssistTelemetrySettings mt, st;
    mt.arms[2] = mt.arms[3] = false;
    mt.state_messages = mt.assist = false;
    mt.faults_channel = "master/faults";
    st.arms[0] = st.arms[1] = false;
    st.faults_channel = "slave/faults";
    mt.queue_depth = st.queue_depth = 4096;
    js.loop_stats_channel = "master/loop/stats";
    if (!master_js.open(bus, js, error)) return false;
    js.loop_stats_channel = "slave/loop/stats";
    if (!slave_js.open(bus, js, error) || !master_tm.open(bus, mt, error) || !slave_tm.open(bus, st, error)) return false;
    for (auto* t : {&master_js, &slave_js}) t->start_worker(1);
    for (auto* t : {&master_tm, &slave_tm}) t->start_worker(1);
    MasterSideSettings ms;
    ms.dt = dt;
    ms.impedance = settings.impedance;
    SlaveSideSettings ss;
    ss.master_max_age_ns = 50000000;  // this VM stalls a thread for several ms now and then
    ms.command_max_age_ns = 50000000;
    if (!master_side_init(master, &master_arms, ms, bus, &master_js, &master_tm, error) ||
        !slave_side_init(slave, &assist, ss, bus, &slave_js, &slave_tm, error)) {
      return false;
    }
    receiver.start(bus, 5);
    LoopSettings ls;
    ls.rate_hz = config.loop.rate_hz;
    ls.max_consecutive_overruns = 1000000;
    return master_loop.start(master_hal.handle, ls, master_side_callbacks(master)) &&
           slave_loop.start(slave_hal.handle, ls, slave_side_callbacks(slave));
  }

  // One period of each side; the simulated clocks run unpaced, so the wall time between steps is
  // a bus round trip's worth, far below the staleness limit.
  void step_both(bool master_too = true) {
    if (master_too) master_loop.step();
    std::this_thread::sleep_for(std::chrono::microseconds(100));
    slave_loop.step();
  }
};

TEST(LcmSides, TicksAllocateNothingAndAWithheldMasterEndsInTheHold) {
  Sides s;
  std::string error;
  if (!s.open(&error)) {
    if (error.find("udpm unusable") == 0) GTEST_SKIP() << error;
    FAIL() << error;
  }
  for (int k = 0; k < 300; ++k) s.step_both();
  ASSERT_TRUE(s.slave.started) << "the slave never heard both masters";
  EXPECT_EQ(s.slave.holds, 0u);
  EXPECT_EQ(s.assist.fsm.state, FsmState::kTeleopIdle);
  EXPECT_TRUE(s.master.command_fresh[0] && s.master.command_fresh[1]);

  const uint64_t lost_before = s.master.lost_ticks;
  uint64_t master_allocations = 0, slave_allocations = 0;
  for (int k = 0; k < 2000; ++k) {
    {
      const test_support::AllocationScope scope;
      s.master_loop.step();
      master_allocations += scope.allocations();
    }
    std::this_thread::sleep_for(std::chrono::microseconds(100));
    const test_support::AllocationScope scope;
    s.slave_loop.step();
    slave_allocations += scope.allocations();
  }
  if (test_support::allocation_counting_active()) {
    EXPECT_EQ(master_allocations, 0u);
    EXPECT_EQ(slave_allocations, 0u);
  }
  EXPECT_EQ(s.slave.holds, 0u);
  EXPECT_EQ(s.master.lost_ticks, lost_before);

  // The master stops ticking: after the age limit the slave holds, and the assist is in its fault state.
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(120)) s.step_both(false);
  EXPECT_EQ(s.slave.holds, 1u);
  EXPECT_TRUE(s.slave.hold);
  EXPECT_EQ(s.assist.fsm.state, FsmState::kFault);
  EXPECT_EQ(s.slave_loop.last_output().arm[HAL_ARM_PSM1].mode, HAL_MODE_HOLD);
  EXPECT_EQ(s.slave_loop.last_output().arm[HAL_ARM_PSM2].mode, HAL_MODE_HOLD);
  // Fresh state again without the operator's reset: still holding.
  for (int k = 0; k < 200; ++k) s.step_both();
  EXPECT_TRUE(s.slave.fresh[0] && s.slave.fresh[1]);
  EXPECT_TRUE(s.slave.hold);
  EXPECT_EQ(s.assist.fsm.state, FsmState::kFault);
  EXPECT_EQ(s.slave.resumes, 0u);
}

}  // namespace
