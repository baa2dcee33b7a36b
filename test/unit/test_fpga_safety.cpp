// The FPGA backend's safety with the emulator playing the boards: the watchdog trips when the
// controller stops (emulator in lockstep, and free-running in real time), and each injected fault
// is named (board and axis in the fault report) and ends in the safe state - the affected
// amplifiers off on the boards, as the emulator sees them - within one control period of the
// moment its check can know (the check's own latency: 10 ms for the potentiometer, 100 reads for
// the current feedback, 2 stale reads for a stopped board, none for the rest; an open safety
// relay, the emergency stop, too). The controller is
// the plain gravity-hold one, which never disables anything by itself: the safe state is the
// backend's own doing.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "app/config_file.h"
#include "app/run_config.h"
#include "core/control/gravity_hold.h"
#include "core/loop/control_loop.h"
#include "core/robot/arm_set.h"
#include "hal/fpga/fpga_backend.h"
#include "sim_hal/fpga_emulator/fpga_emulator.h"

using namespace suture;
using sim::FpgaFaultKind;
using sim::FpgaFaultSpec;

namespace {

constexpr int64_t kMs = 1000000;

std::string window_path(const char* name) {
  struct stat st;
  const std::string dir = stat("/dev/shm", &st) == 0 && S_ISDIR(st.st_mode) ? "/dev/shm" : "/tmp";
  return dir + "/suture-test-fpga-" + std::to_string(getpid()) + "-" + name;
}

// Gravity hold, or every arm disabled while `disable` is set (an operator acknowledging a fault).
struct Controller {
  GravityHoldController hold;
  bool disable = false;
};

bool controller_tick(void* context, const hal_input_frame& in, hal_output_frame& out) {
  Controller& c = *static_cast<Controller*>(context);
  const bool ok = gravity_hold_tick(&c.hold, in, out);
  if (c.disable) fill_safe_output(in, out);
  return ok;
}

struct SafetyRig {
  RunConfig config;
  ArmSet arms;
  Controller controller;
  ControlLoop loop;
  std::unique_ptr<sim::FpgaEmulator> emulator;
  hal_backend* handle = nullptr;

  ~SafetyRig() {
    if (handle) fpga_hal_methods.close(handle);
    if (emulator) emulator->stop();
  }

  // lockstep: board clock and the emulator in lockstep; else host clock, emulator in real time.
  void open(const char* name, bool lockstep = true) {
    ConfigErrors errors;
    const int stale_reads = config.hal.fpga.stale_reads;  // a test may have set it
    ASSERT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors));
    config.hal.fpga.stale_reads = stale_reads;
    config.hal.backend = HalBackend::kFpga;
    config.sim.world = false;
    std::snprintf(config.hal.fpga.device, sizeof config.hal.fpga.device, "%s", window_path(name).c_str());
    config.hal.fpga.clock = lockstep ? FpgaClock::kBoard : FpgaClock::kHost;
    config.hal.fpga.emulator.lockstep = lockstep;
    std::string error;
    ASSERT_TRUE(load_arm_set(config, &arms, &error)) << error;
    sim::FpgaEmulatorSetup setup = sim::fpga_emulator_setup_from(config);
    setup.unlink_on_close = true;
    emulator.reset(sim::FpgaEmulator::create(setup, &error));
    ASSERT_TRUE(emulator) << error;
    emulator->start();
    fpga::FpgaBackendConfig backend_config = fpga::fpga_backend_config_from(config);
    hal_error hal_err{};
    ASSERT_EQ(fpga_hal_methods.open(&backend_config, &handle, &hal_err), 0) << hal_err.message;
    controller.hold.arms = &arms;
    LoopSettings settings;
    settings.rate_hz = config.loop.rate_hz;
    settings.max_consecutive_overruns = 1000;  // a shared test machine may be slow; not under test
    LoopCallbacks callbacks;
    callbacks.context = &controller;
    callbacks.controller = controller_tick;
    ASSERT_TRUE(loop.start(hal_handle{&fpga_hal_methods, handle}, settings, callbacks));
  }

  hal_fault_report report() {
    hal_fault_report r;
    fpga_hal_methods.faults(handle, &r);
    return r;
  }
  bool arm_enabled(int arm) { return emulator->any_amplifier_enabled(arm); }
  bool every_arm_enabled() {
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      if (!arm_enabled(a)) return false;
    }
    return true;
  }
};

// Runs the rig healthy, injects `spec` at a tick's time, and steps until the amplifiers of
// `arm` (every arm if -1) are all off. Returns the delay from the fault's start to the commit
// that turned them off (ns), or -1 if they never went off within `max_ticks`.
int64_t time_to_safe(SafetyRig& rig, FpgaFaultSpec spec, int arm, int max_ticks) {
  rig.loop.run(100);
  EXPECT_TRUE(rig.every_arm_enabled());
  const int64_t period = rig.emulator->period_ns();
  spec.start_ns = rig.emulator->now_ns() + 5 * period;
  std::string error;
  EXPECT_GE(rig.emulator->inject(spec, &error), 0) << error;
  for (int k = 0; k < max_ticks; ++k) {
    rig.loop.step();
    // The emulator has committed this tick's post at now - period and run one period.
    const int64_t committed_at = rig.emulator->now_ns() - period;
    bool off = true;
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      if ((arm < 0 || a == arm) && rig.arm_enabled(a)) off = false;
    }
    if (off) return committed_at - spec.start_ns;
  }
  return -1;
}

void expect_message(const hal_fault_report& report, const char* text) {
  EXPECT_NE(std::string(report.last_message).find(text), std::string::npos)
      << "last message: \"" << report.last_message << "\", expected it to contain \"" << text << "\"";
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The watchdog.

TEST(FpgaSafety, WatchdogTripsWhenTheControllerStopsInLockstep) {
  SafetyRig rig;
  rig.open("watchdog");
  rig.loop.run(100);
  ASSERT_TRUE(rig.every_arm_enabled());
  // The controller stops; time goes on without it. The period is 30 ms from the last kick.
  rig.emulator->advance(29 * kMs);
  EXPECT_TRUE(rig.every_arm_enabled()) << "expired before its period";
  rig.emulator->advance(2 * kMs);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) EXPECT_FALSE(rig.arm_enabled(a)) << arm_name(a);
  for (int board = 0; board < 8; ++board) EXPECT_TRUE(rig.emulator->watchdog_expired(board)) << "board " << board;
  // The PSMs' brakes hold them (the simulated arm is disabled, not in an effort mode).
  EXPECT_EQ(rig.emulator->sim().arm(HAL_ARM_PSM1).active_mode(), HAL_MODE_DISABLED);

  // The controller comes back: the backend names the fault and keeps every arm off although
  // gravity hold asks for them.
  rig.loop.run(3);
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.active & HAL_FAULT_WATCHDOG);
  expect_message(report, "watchdog expired: amplifiers off (no command within 30 ms)");
  expect_message(report, "board ");
  for (int a = 0; a < HAL_ARM_COUNT; ++a) EXPECT_FALSE(rig.arm_enabled(a)) << arm_name(a);
  EXPECT_TRUE(rig.loop.last_input().arm[HAL_ARM_PSM1].axis_status[0] & HAL_AXIS_AMPLIFIER_FAULT);

  // Acknowledged (the arms commanded disabled), the boards clear and the arms may run again.
  rig.controller.disable = true;
  rig.loop.run(3);
  rig.controller.disable = false;
  rig.loop.run(3);
  EXPECT_TRUE(rig.every_arm_enabled());
  EXPECT_FALSE(rig.report().active & HAL_FAULT_WATCHDOG);
}

TEST(FpgaSafety, WatchdogTripsInRealTimeWhenTheControllerStops) {
  SafetyRig rig;
  rig.config.hal.fpga.stale_reads = 50;  // a loaded machine may delay the emulator's thread
  rig.open("watchdog-rt", /*lockstep=*/false);
  rig.loop.run(200);  // 200 ms of real time, host clock
  ASSERT_TRUE(rig.every_arm_enabled()) << rig.report().last_message << ", loop faults " << rig.loop.faults();
  // Wait for the boards' time (a loaded machine may slow the emulator's thread) to pass the period.
  const int64_t stopped = rig.emulator->now_ns();
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (rig.emulator->now_ns() - stopped < 40 * kMs && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  for (int a = 0; a < HAL_ARM_COUNT; ++a) EXPECT_FALSE(rig.arm_enabled(a)) << arm_name(a);
  for (int board = 0; board < 8; ++board) EXPECT_TRUE(rig.emulator->watchdog_expired(board)) << "board " << board;
  EXPECT_GE(rig.emulator->now_ns() - stopped, 40 * kMs);
}

// ---------------------------------------------------------------------------------------------
// Each fault: named, and safe within one period of when its check can know.

TEST(FpgaSafety, AFlippedEncoderPowersItsArmOffAtOnce) {
  SafetyRig rig;
  rig.open("flip");
  FpgaFaultSpec spec;
  spec.kind = FpgaFaultKind::kFlipEncoder;
  spec.board = 4;  // PSM1 axes 0-3
  spec.slot = 1;
  const int64_t delay = time_to_safe(rig, spec, HAL_ARM_PSM1, 50);
  ASSERT_GE(delay, 0) << "never safe";
  EXPECT_LE(delay, rig.emulator->period_ns());
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.latched & HAL_FAULT_SENSOR);
  expect_message(report, "PSM1 axis 1 (board 4 slot 1): encoder jumped by");
  // Only the faulty arm.
  EXPECT_TRUE(rig.arm_enabled(HAL_ARM_MTMR));
  EXPECT_TRUE(rig.arm_enabled(HAL_ARM_PSM2));
}

TEST(FpgaSafety, APotentiometerDisagreementPowersItsArmOffAfterTheLatency) {
  SafetyRig rig;
  rig.open("pot");
  FpgaFaultSpec spec;
  spec.kind = FpgaFaultKind::kPotDisagreement;
  spec.board = 5;  // PSM1 axes 4-6
  spec.slot = 0;
  spec.offset = 0.2;  // rad, beyond the 5 deg tolerance
  const int64_t delay = time_to_safe(rig, spec, HAL_ARM_PSM1, 100);
  ASSERT_GE(delay, 0) << "never safe";
  const int64_t latency = 10 * kMs;
  EXPECT_GE(delay, latency) << "tripped before the disagreement lasted pot_latency_ms";
  EXPECT_LE(delay, latency + rig.emulator->period_ns());
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.latched & HAL_FAULT_SENSOR);
  expect_message(report, "PSM1 axis 4 (board 5 slot 0): encoder and potentiometer disagree by 0.2000 rad for 10 ms");
  EXPECT_TRUE(rig.loop.last_input().arm[HAL_ARM_PSM1].axis_status[4] & HAL_AXIS_ENCODER_FAULT);
}

TEST(FpgaSafety, APowerLossIsNamedAndTheWholeArmGoesOff) {
  SafetyRig rig;
  rig.open("power");
  FpgaFaultSpec spec;
  spec.kind = FpgaFaultKind::kPowerLoss;
  spec.board = 2;  // MTML axes 0-3; its board 3 has power
  const int64_t delay = time_to_safe(rig, spec, HAL_ARM_MTML, 50);
  ASSERT_GE(delay, 0) << "never safe";
  EXPECT_LE(delay, rig.emulator->period_ns());
  EXPECT_FALSE(rig.emulator->power_good(2));
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.latched & HAL_FAULT_POWER);
  expect_message(report, "board 2 (MTML): motor power lost");
  EXPECT_TRUE(rig.arm_enabled(HAL_ARM_MTMR));
}

TEST(FpgaSafety, AnOpenSafetyRelayIsAnEmergencyStopThatEndsWhenTheChainCloses) {
  SafetyRig rig;
  rig.open("relay");
  FpgaFaultSpec spec;
  spec.kind = FpgaFaultKind::kSafetyRelayOpen;
  spec.board = 4;  // PSM1 axes 0-3
  spec.duration_ns = 20 * kMs;
  const int64_t delay = time_to_safe(rig, spec, HAL_ARM_PSM1, 50);
  ASSERT_GE(delay, 0) << "never safe";
  EXPECT_LE(delay, rig.emulator->period_ns());
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.active & HAL_FAULT_EMERGENCY_STOP);
  expect_message(report, "board 4 (PSM1): safety relay open (emergency stop)");
  EXPECT_TRUE(rig.arm_enabled(HAL_ARM_MTMR));
  // The chain closes again: the stop is no longer active (an operator's reset may follow).
  rig.loop.run(30);
  EXPECT_FALSE(rig.report().active & HAL_FAULT_EMERGENCY_STOP);
}

TEST(FpgaSafety, AnAmplifierFaultTakesTheArmOffAndClearsWhenAcknowledged) {
  SafetyRig rig;
  rig.open("amplifier");
  FpgaFaultSpec spec;
  spec.kind = FpgaFaultKind::kAmplifierFault;
  spec.board = 6;  // PSM2 axes 0-3
  spec.slot = 2;
  spec.duration_ns = 20 * kMs;
  const int64_t delay = time_to_safe(rig, spec, HAL_ARM_PSM2, 50);
  ASSERT_GE(delay, 0) << "never safe";
  EXPECT_LE(delay, rig.emulator->period_ns());
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.latched & HAL_FAULT_AMPLIFIER);
  expect_message(report, "PSM2 axis 2 (board 6 slot 2): amplifier fault");
  // Still asked for, the arm stays off after the fault is over...
  rig.loop.run(30);
  EXPECT_FALSE(rig.arm_enabled(HAL_ARM_PSM2));
  // ...until the controller commands it disabled; then it can be enabled again.
  rig.controller.disable = true;
  rig.loop.run(3);
  rig.controller.disable = false;
  rig.loop.run(3);
  EXPECT_TRUE(rig.every_arm_enabled());
}

TEST(FpgaSafety, CurrentFeedbackBeyondItsLimitPowersTheArmOffAfterTheViolationCount) {
  SafetyRig rig;
  rig.open("current");
  FpgaFaultSpec spec;
  spec.kind = FpgaFaultKind::kCurrentRunaway;
  spec.board = 0;  // MTMR axis 1
  spec.slot = 1;
  const int64_t delay = time_to_safe(rig, spec, HAL_ARM_MTMR, 200);
  ASSERT_GE(delay, 0) << "never safe";
  const int64_t period = rig.emulator->period_ns();
  // More than 100 consecutive violations: the 101st read trips.
  EXPECT_GE(delay, 100 * period);
  EXPECT_LE(delay, 101 * period);
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.latched & HAL_FAULT_AMPLIFIER);
  expect_message(report, "MTMR axis 1 (board 0 slot 1): current feedback 6.25 A beyond 5.00 A for 101 consecutive reads");
  EXPECT_TRUE(rig.loop.last_input().arm[HAL_ARM_MTMR].axis_status[1] & HAL_AXIS_CURRENT_LIMIT);
}

TEST(FpgaSafety, ABoardThatStopsUpdatingFailsTheReadAndEveryArmGoesOff) {
  SafetyRig rig;
  rig.open("stopped");
  FpgaFaultSpec spec;
  spec.kind = FpgaFaultKind::kStopUpdating;
  spec.board = 5;
  const int64_t delay = time_to_safe(rig, spec, /*every arm*/ -1, 50);
  ASSERT_GE(delay, 0) << "never safe";
  // Two stale reads are tolerated (flagged); the third fails.
  EXPECT_LE(delay, 3 * rig.emulator->period_ns());
  EXPECT_TRUE(rig.loop.faults() & static_cast<uint32_t>(LoopFault::kReadFailed));
  const hal_fault_report report = rig.report();
  EXPECT_TRUE(report.latched & HAL_FAULT_COMMUNICATION);
  expect_message(report, "board 5 (PSM1): registers not updated for 3 reads");
}
