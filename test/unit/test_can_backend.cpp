// The socketcan backend against the drive emulator over socketpairs carrying struct can_frame
// (this host's kernel has no CAN): start-up, the cyclic exchange, every named fault ending in the
// safe state within one period, the controller's trajectory equal to the simulated HAL's, no
// allocation on the tick, one send call per bus per period.
#include <gtest/gtest.h>

#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "app/config_file.h"
#include "core/assist/assist_config.h"
#include "core/assist/assist_controller.h"
#include "app/run_config.h"
#include "core/loop/control_loop.h"
#include "core/robot/arm_set.h"
#include "hal/socketcan/can_port.h"
#include "hal/socketcan/socketcan_backend.h"
#include "sim_hal/can_emulator/drive_emulator.h"
#include "sim_hal/can_emulator/hil_scenarios.h"
#include "sim_hal/sim_backend.h"
#include "test/support/alloc_counter.h"

using namespace suture;
using namespace suture::can;
using suture::sim::DriveEmulator;
using suture::sim::EmulatorFault;
using suture::sim::SimBackend;

namespace {

struct FakeClock {
  std::atomic<int64_t> t{0};
};
int64_t fake_now(void* c) { return static_cast<FakeClock*>(c)->t.load(); }
void fake_sleep_until(void* c, int64_t deadline) {
  auto& t = static_cast<FakeClock*>(c)->t;
  if (t.load() < deadline) t.store(deadline);
}

RunConfig hil_config(bool world) {
  RunConfig c;
  ConfigErrors errors;
  EXPECT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/hil_can.json", &c, &errors));
  c.sim.world = world;
  return c;
}

SimBackend* open_sim(const RunConfig& config) {
  sim::SimBackendConfig sc = sim::sim_backend_config_from(config);
  sc.with_world = config.sim.world;
  hal_error e{};
  SimBackend* s = SimBackend::create(sc, &e);
  EXPECT_NE(s, nullptr) << e.message;
  return s;
}

// The backend on one end of a socketpair per bus, the emulator (in its own thread) on the other.
struct CanRig {
  RunConfig config;
  CanBackendConfig can;
  CanBackendConfig emulator_can;  // what the emulator plays (the same unless a test changes it)
  SimBackend* sim = nullptr;
  DriveEmulator emulator;
  int backend_fd[kMaxBuses] = {-1, -1, -1, -1};
  int emulator_fd[kMaxBuses] = {-1, -1, -1, -1};
  FakeClock clock;
  std::atomic<bool> stop{false};
  std::thread thread;
  CanBackend* backend = nullptr;
  hal_error error{};

  explicit CanRig(bool world = false) : config(hil_config(world)) {
    std::string text;
    EXPECT_TRUE(can_backend_config_from(config, &can, &text)) << text;
    // The emulator runs in a thread of a shared machine: give its answers time (the simulated
    // clock does not move while read() waits, so this changes no figure but the wall time).
    can.read_wait_ns = 50000000;
    emulator_can = can;
  }
  CanRig(const CanRig&) = delete;
  CanRig& operator=(const CanRig&) = delete;

  // Creates the sim and emulator (with `faults`), starts the emulator thread, opens the backend.
  bool open(const std::vector<std::string>& faults = {}, sim::HilScenario* scenario = nullptr) {
    sim = open_sim(config);
    if (!sim) return false;
    std::string text;
    if (scenario && !sim::hil_scenario_prepare(*scenario, config, *sim, &text)) {
      ADD_FAILURE() << text;
      return false;
    }
    sim::EmulatorClock ec{&clock, fake_now};
    if (!emulator.init(emulator_can, sim, &ec, &text)) {
      ADD_FAILURE() << text;
      return false;
    }
    for (const std::string& f : faults) {
      EmulatorFault fault;
      if (!sim::parse_emulator_fault(f.c_str(), emulator_can, &fault, &text) || !emulator.add_fault(fault, &text)) {
        ADD_FAILURE() << text;
        return false;
      }
    }
    for (int b = 0; b < can.bus_count; ++b) {
      int sv[2];
      if (socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv) != 0) return false;
      const int size = 1 << 20;
      for (int s : sv) {
        setsockopt(s, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
        setsockopt(s, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
      }
      backend_fd[b] = sv[0];
      emulator_fd[b] = sv[1];
    }
    thread = std::thread([this] { emulator.run(emulator_fd, &stop, 0); });
    CanClock cc{&clock, fake_now, fake_sleep_until};
    backend = can_backend_create(can, backend_fd, &cc, &error);
    return backend != nullptr;
  }

  hal_handle handle() const { return hal_handle{&socketcan_hal_methods, as_hal_backend(backend)}; }

  ~CanRig() {
    if (backend) can_backend_destroy(backend);
    stop.store(true, std::memory_order_release);
    if (thread.joinable()) thread.join();
    for (int b = 0; b < kMaxBuses; ++b) {
      if (backend_fd[b] >= 0) close(backend_fd[b]);
      if (emulator_fd[b] >= 0) close(emulator_fd[b]);
    }
    delete sim;
  }
};

// A controller that holds every arm powered: masters at zero effort plus gravity is not needed
// here; the slaves at the position they read first.
struct HoldController {
  bool started = false;
  hal_input_frame first{};
};
bool hold_tick(void* context, const hal_input_frame& in, hal_output_frame& out) {
  HoldController& c = *static_cast<HoldController*>(context);
  if (!c.started) {
    c.first = in;
    c.started = true;
  }
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    hal_arm_output& o = out.arm[a];
    o.amplifier_enable = 1;
    if (a == HAL_ARM_MTMR || a == HAL_ARM_MTML) {
      o.mode = HAL_MODE_EFFORT;
      for (int i = 0; i < HAL_MAX_AXES; ++i) o.effort[i] = 0.0;
    } else {
      o.mode = HAL_MODE_POSITION;
      for (int i = 0; i < HAL_MAX_AXES; ++i) {
        o.position[i] = c.first.arm[a].position[i];
        o.velocity[i] = 0.0;
      }
    }
  }
  return true;
}

// The emulator answers in its own thread; with a delay it may still be working on the last SYNC.
// Its state (applied(), steps()) is read only after this: syncs() is the hand-off.
void settle(CanRig& rig) {
  for (int i = 0; i < 2000 && rig.emulator.syncs() < can_backend_stats(rig.backend).syncs; ++i) usleep(1000);
}

bool every_arm_disabled(const hal_output_frame& applied) {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (applied.arm[a].mode != HAL_MODE_DISABLED) return false;
  }
  return true;
}

bool every_arm_powered(const hal_output_frame& applied) {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (applied.arm[a].mode == HAL_MODE_DISABLED || !applied.arm[a].amplifier_enable) return false;
  }
  return true;
}

}  // namespace

TEST(CanBackend, StartsUpEnablesTheDrivesAndMirrorsTheSimulatedState) {
  CanRig rig;
  ASSERT_TRUE(rig.open()) << rig.error.message;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    for (int i = 0; i < rig.can.arms[a].axis_count; ++i) {
      EXPECT_EQ(can_backend_drive_state(rig.backend, a, i), DriveState::kSwitchedOn);
    }
  }
  HoldController hold;
  ControlLoop loop;
  LoopSettings settings;
  settings.rate_hz = rig.config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = &hold;
  callbacks.controller = hold_tick;
  ASSERT_TRUE(loop.start(rig.handle(), settings, callbacks));
  loop.run(20);
  EXPECT_EQ(loop.faults(), 0u);
  settle(rig);
  EXPECT_TRUE(every_arm_powered(rig.emulator.applied()));
  EXPECT_EQ(rig.emulator.steps(), 19u);  // the first SYNC samples only
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    for (int i = 0; i < rig.can.arms[a].axis_count; ++i) {
      EXPECT_EQ(can_backend_drive_state(rig.backend, a, i), DriveState::kOperationEnabled);
    }
  }
  // What the controller read equals the emulator's sample, to the bus's resolution.
  const hal_input_frame& got = loop.last_input();
  const hal_input_frame& truth = rig.emulator.sample();
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    const CanArmSetup& arm = rig.can.arms[a];
    for (int i = 0; i < arm.axis_count; ++i) {
      EXPECT_NEAR(got.arm[a].position[i], truth.arm[a].position[i], 0.51 / arm.counts_per_unit[i]);
      EXPECT_NEAR(got.arm[a].velocity[i], truth.arm[a].velocity[i], 0.51 * arm.velocity_lsb[i]);
      EXPECT_NEAR(got.arm[a].effort[i], truth.arm[a].effort[i], 0.51 * arm.current_lsb_A * arm.torque_per_amp[i]);
      EXPECT_EQ(got.arm[a].axis_status[i], 0u);
    }
  }
  // The slaves hold where they were: the emulator's CSP drives got the first reading back.
  for (int i = 0; i < 7; ++i) {
    EXPECT_NEAR(rig.sim->arm(HAL_ARM_PSM1).position()[i], hold.first.arm[HAL_ARM_PSM1].position[i], 2e-3);
  }
  const CanBackendStats& stats = can_backend_stats(rig.backend);
  EXPECT_EQ(stats.syncs, 20u);
  EXPECT_EQ(stats.stale_axes, 0u);
}

TEST(CanBackend, TheTickAllocatesNothingAndSendsOneBatchPerBus) {
  CanRig rig;
  ASSERT_TRUE(rig.open()) << rig.error.message;
  HoldController hold;
  ControlLoop loop;
  LoopSettings settings;
  settings.rate_hz = rig.config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = &hold;
  callbacks.controller = hold_tick;
  ASSERT_TRUE(loop.start(rig.handle(), settings, callbacks));
  loop.run(5);  // the enable sequence is over
  const uint64_t calls_before = can_backend_stats(rig.backend).send_calls;
  const uint64_t sent_before = can_backend_stats(rig.backend).frames_sent;
  {
    test_support::AllocationScope scope;
    loop.run(50);
    if (test_support::allocation_counting_active()) {
      EXPECT_EQ(scope.allocations(), 0u);
    }
  }
  EXPECT_EQ(loop.faults(), 0u);
  // Per period and bus: one call for SYNC in read(), one for the batch of targets in write().
  EXPECT_EQ(can_backend_stats(rig.backend).send_calls - calls_before, 50u * 2u * 2u);
  // Targets: MTMs 7 each, PSMs 7 each; SYNC: 2.
  EXPECT_EQ(can_backend_stats(rig.backend).frames_sent - sent_before, 50u * (28u + 2u));
}

// ---- faults: each named, each the safe state from the next SYNC on ----

struct FaultCase {
  const char* fault;
  uint32_t bit;
  const char* message;   // part of faults().last_message
};

class CanFault : public ::testing::TestWithParam<FaultCase> {};

TEST_P(CanFault, EndsInTheSafeStateWithinOnePeriod) {
  const FaultCase& fc = GetParam();
  CanRig rig;
  ASSERT_TRUE(rig.open({fc.fault})) << rig.error.message;
  HoldController hold;
  ControlLoop loop;
  LoopSettings settings;
  settings.rate_hz = rig.config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = &hold;
  callbacks.controller = hold_tick;
  ASSERT_TRUE(loop.start(rig.handle(), settings, callbacks));
  // Run until the backend reports the fault (heartbeat faults need the timeout to pass).
  int detected_tick = -1;
  for (int k = 0; k < 200 && detected_tick < 0; ++k) {
    loop.step();
    hal_fault_report report{};
    socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
    if (report.latched) detected_tick = k;
  }
  ASSERT_GE(detected_tick, 0) << "no fault reported for " << fc.fault;
  settle(rig);
  EXPECT_TRUE(every_arm_powered(rig.emulator.applied())) << "the arms were powered until the fault was seen";
  hal_fault_report report{};
  socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
  EXPECT_TRUE(report.latched & fc.bit) << std::hex << report.latched;
  EXPECT_NE(std::string(report.last_message).find(fc.message), std::string::npos) << report.last_message;
  EXPECT_NE(loop.faults(), 0u) << "the loop saw the failed read";
  // The next SYNC applies the shutdown the backend sent in the same tick: amplifiers off.
  loop.step();
  settle(rig);
  EXPECT_TRUE(every_arm_disabled(rig.emulator.applied())) << fc.fault;
  loop.run(5);
  settle(rig);
  EXPECT_TRUE(every_arm_disabled(rig.emulator.applied())) << fc.fault;
}

// Fault times are SYNC counts; 10 = after the enable sequence. Node 23 is PSM1 axis 2 (vcan0),
// 13 is MTML axis 2 (vcan1), 41 the IO node.
INSTANTIATE_TEST_SUITE_P(
    EveryFault, CanFault,
    ::testing::Values(FaultCase{"stop_heartbeat:PSM1.2@10", HAL_FAULT_COMMUNICATION, "PSM1 axis 2 (node 23, vcan0): heartbeat lost"},
                      FaultCase{"emcy:MTML.2@10", HAL_FAULT_AMPLIFIER, "MTML axis 2 (node 13, vcan1): EMCY 0x2310"},
                      FaultCase{"disable:PSM1.5@10", HAL_FAULT_AMPLIFIER, "PSM1 axis 5 (node 26, vcan0): left operation enabled (now switch on disabled)"},
                      FaultCase{"preop:IO@10", HAL_FAULT_COMMUNICATION, "IO node (node 41, vcan0): left operational (heartbeat says pre-operational)"},
                      FaultCase{"drop:PSM1.0@10", HAL_FAULT_COMMUNICATION, "PSM1 axis 0 (node 21, vcan0): no feedback PDO for 3 periods"},
                      FaultCase{"drop:all@10", HAL_FAULT_COMMUNICATION, "no feedback PDO for 3 periods"},
                      FaultCase{"corrupt:MTMR.7@10", HAL_FAULT_PROTOCOL, "vcan0: frame 0x188 [7]: axis feedback PDO of the wrong length"},
                      FaultCase{"delay:all@10=4000", HAL_FAULT_COMMUNICATION, "no feedback PDO for 3 periods"},
                      FaultCase{"bus_off:vcan1@10", HAL_FAULT_COMMUNICATION, "vcan1: bus-off"},
                      FaultCase{"error_passive:vcan0@10", HAL_FAULT_COMMUNICATION, "vcan0: error-passive"}));

TEST(CanBackend, AnUnexpectedFrameIsCountedNotAppliedAndStopsTheRobot) {
  CanRig rig;
  ASSERT_TRUE(rig.open()) << rig.error.message;
  HoldController hold;
  ControlLoop loop;
  LoopSettings settings;
  settings.rate_hz = rig.config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = &hold;
  callbacks.controller = hold_tick;
  ASSERT_TRUE(loop.start(rig.handle(), settings, callbacks));
  loop.run(10);
  const double before = loop.last_input().arm[HAL_ARM_PSM1].position[0];
  // A feedback PDO from node 99, which is nobody on vcan0, claiming a far position.
  AxisFeedback fb;
  fb.position = 12345678;
  const can_frame stray = axis_feedback_frame(99, fb);
  ASSERT_EQ(send_frames(rig.emulator_fd[0], &stray, 1), 1);
  loop.step();
  hal_fault_report report{};
  socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
  EXPECT_TRUE(report.latched & HAL_FAULT_PROTOCOL);
  EXPECT_EQ(report.protocol_errors, 1u);
  EXPECT_NE(std::string(report.last_message).find("vcan0: frame 0x1E3 [8]: no such node on this bus (not applied)"),
            std::string::npos)
      << report.last_message;
  EXPECT_NEAR(loop.last_input().arm[HAL_ARM_PSM1].position[0], before, 1e-3);
  loop.step();
  settle(rig);
  EXPECT_TRUE(every_arm_disabled(rig.emulator.applied()));
}

TEST(CanBackend, AModeTheDrivesDoNotRunIsRefusedAndTheArmDisabled) {
  CanRig rig;
  ASSERT_TRUE(rig.open()) << rig.error.message;
  hal_input_frame in{};
  hal_output_frame out{};
  ASSERT_EQ(socketcan_hal_methods.read(as_hal_backend(rig.backend), &in), 0);
  out.arm[HAL_ARM_MTMR].mode = HAL_MODE_POSITION;  // a CST drive
  out.arm[HAL_ARM_MTMR].amplifier_enable = 1;
  ASSERT_EQ(socketcan_hal_methods.write(as_hal_backend(rig.backend), &out), 0);
  hal_fault_report report{};
  socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
  EXPECT_NE(std::string(report.last_message).find("MTMR: mode POSITION is not what its drives run (EFFORT)"),
            std::string::npos)
      << report.last_message;
  EXPECT_EQ(socketcan_hal_methods.read(as_hal_backend(rig.backend), &in), -1);
}

// ---- start-up refusals ----

TEST(CanBackend, AMissingNodeIsNamedAtStartUp) {
  CanRig rig;
  rig.can.startup_timeout_ms = 100;
  rig.emulator_can.arms[HAL_ARM_PSM2].present = false;  // the bus has no PSM2 drives
  EXPECT_FALSE(rig.open());
  EXPECT_NE(std::string(rig.error.message).find("socketcan: no boot-up from PSM2 axis 0 (node 31, vcan1) within 100 ms (and 7 more nodes)"),
            std::string::npos)
      << rig.error.message;
}

TEST(CanBackend, AWrongDeviceAtANodeIdIsNamedAtStartUp) {
  CanRig rig;
  rig.can.startup_timeout_ms = 200;
  // The emulator's PSM1 trocar sensor and IO module swap node ids: node 41 answers as a force
  // sensor where the backend expects the IO module.
  rig.emulator_can.io_node = 42;
  rig.emulator_can.trocar_node[0] = 41;
  EXPECT_FALSE(rig.open());
  EXPECT_NE(std::string(rig.error.message)
                .find("socketcan: IO node (node 41, vcan0): device type 0x00040194, expected 0x000F0191 (a CiA 401 IO module)"),
            std::string::npos)
      << rig.error.message;
}

TEST(CanBackend, AnOverloadedBusIsRefusedBeforeAnyFrame) {
  CanRig rig;
  rig.can.rate_hz = 1000;
  EXPECT_FALSE(rig.open());
  EXPECT_NE(std::string(rig.error.message).find("bus vcan0: planned load"), std::string::npos) << rig.error.message;
  EXPECT_EQ(rig.emulator.syncs(), 0u);
}

// ---- the controller over the bus follows the simulated HAL's trajectory ----

namespace {

struct Trajectory {
  std::vector<double> psm1;  // joints 0-6 per tick
  std::vector<double> mtmr;  // joints 0-7 per tick
  uint32_t faults = 0;
};

struct Recorder {
  AssistController* assist;
  Trajectory* out;
};
bool record_tick(void* context, const hal_input_frame& in, hal_output_frame& out) {
  Recorder& r = *static_cast<Recorder*>(context);
  const bool ok = assist_tick(r.assist, in, out);
  for (int i = 0; i < 7; ++i) r.out->psm1.push_back(in.arm[HAL_ARM_PSM1].position[i]);
  for (int i = 0; i < 8; ++i) r.out->mtmr.push_back(in.arm[HAL_ARM_MTMR].position[i]);
  return ok;
}
void record_hal_faults(void* context, const hal_fault_report& report) {
  assist_take_hal_faults(*static_cast<Recorder*>(context)->assist, report);
}

void run_assist(const hal_handle& hal, const RunConfig& config, int ticks, Trajectory* out) {
  // Fresh each run: assist_init does not undo everything a run leaves (the start-up alignment).
  std::unique_ptr<ArmSet> arms_owner(new ArmSet());
  std::unique_ptr<AssistController> assist_owner(new AssistController());
  ArmSet& arms = *arms_owner;
  AssistController& assist = *assist_owner;
  AssistSettings settings;
  std::string error;
  ASSERT_TRUE(load_arm_set(config, &arms, &error) && assist_settings_from(config, &settings, &error)) << error;
  ASSERT_TRUE(assist_init(assist, &arms, settings, 1.0 / config.loop.rate_hz, &error)) << error;
  Recorder rec{&assist, out};
  out->psm1.reserve(static_cast<size_t>(ticks) * 7);
  out->mtmr.reserve(static_cast<size_t>(ticks) * 8);
  ControlLoop loop;
  LoopSettings settings_loop;
  settings_loop.rate_hz = config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = &rec;
  callbacks.controller = record_tick;
  callbacks.hal_faults = record_hal_faults;
  ASSERT_TRUE(loop.start(hal, settings_loop, callbacks));
  loop.run(static_cast<uint64_t>(ticks));
  out->faults = loop.faults();
  EXPECT_EQ(assist.fsm.state, FsmState::kTeleopActive);
}

}  // namespace

TEST(CanBackend, TelemanipulationOverTheBusFollowsTheSimulatedHal) {
  sim::HilScenario scenario = sim::HilScenario::kTelemanipulation;
  const int ticks = static_cast<int>(sim::hil_scenario_duration_ns(scenario) / 5000000);
  Trajectory reference, over_can;
  {
    const RunConfig config = hil_config(true);
    std::unique_ptr<SimBackend> sim(open_sim(config));
    ASSERT_TRUE(sim);
    std::string error;
    ASSERT_TRUE(sim::hil_scenario_prepare(scenario, config, *sim, &error)) << error;
    run_assist(hal_handle{&sim_hal_methods, sim::as_hal_backend(sim.get())}, config, ticks, &reference);
  }
  {
    CanRig rig(true);
    ASSERT_TRUE(rig.open({}, &scenario)) << rig.error.message;
    run_assist(rig.handle(), rig.config, ticks, &over_can);
  }
  EXPECT_EQ(reference.faults, 0u);
  EXPECT_EQ(over_can.faults, 0u);
  ASSERT_EQ(reference.psm1.size(), over_can.psm1.size());
  double worst_psm = 0.0, worst_mtm = 0.0, moved = 0.0;
  for (size_t k = 0; k < reference.psm1.size(); ++k) {
    worst_psm = std::fmax(worst_psm, std::fabs(reference.psm1[k] - over_can.psm1[k]));
    moved = std::fmax(moved, std::fabs(reference.psm1[k] - reference.psm1[k % 7]));
  }
  for (size_t k = 0; k < reference.mtmr.size(); ++k) {
    worst_mtm = std::fmax(worst_mtm, std::fabs(reference.mtmr[k] - over_can.mtmr[k]));
  }
  std::printf("[ figures ] telemanipulation, %d ticks: PSM1 joints moved up to %.4f, |CAN - sim| max %.2e; "
              "MTMR |CAN - sim| max %.2e (rad or m)\n",
              ticks, moved, worst_psm, worst_mtm);
  EXPECT_GT(moved, 0.01);  // the slave did follow the master
  EXPECT_LT(worst_psm, 1e-3);
  EXPECT_LT(worst_mtm, 1e-3);
}

// ---- the sync clock and the velocity-mode slaves ----

namespace {

struct VelocityController {
  double velocity = 0.1;  // rad/s on PSM1 joint 0
};
bool velocity_tick(void* context, const hal_input_frame&, hal_output_frame& out) {
  const VelocityController& c = *static_cast<VelocityController*>(context);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    hal_arm_output& o = out.arm[a];
    o.amplifier_enable = 1;
    o.mode = (a == HAL_ARM_MTMR || a == HAL_ARM_MTML) ? HAL_MODE_EFFORT : HAL_MODE_VELOCITY;
    for (int i = 0; i < HAL_MAX_AXES; ++i) {
      o.effort[i] = 0.0;
      o.velocity[i] = 0.0;
    }
  }
  out.arm[HAL_ARM_PSM1].velocity[0] = c.velocity;
  return true;
}

}  // namespace

TEST(CanBackend, VelocityModeSlavesOnTheSyncClockMoveAsOnTheSimulatedHal) {
  // Reference: the same controller on the simulated HAL.
  const RunConfig config = hil_config(false);
  std::unique_ptr<SimBackend> sim(open_sim(config));
  ASSERT_TRUE(sim);
  VelocityController vc;
  LoopSettings settings;
  settings.rate_hz = config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = &vc;
  callbacks.controller = velocity_tick;
  ControlLoop reference;
  ASSERT_TRUE(reference.start(hal_handle{&sim_hal_methods, sim::as_hal_backend(sim.get())}, settings, callbacks));
  reference.run(200);

  CanRig rig;
  rig.can.slave_mode = rig.emulator_can.slave_mode = CanSlaveMode::kVelocity;
  rig.can.clock = CanClockSource::kSync;
  // The rig gives its fake clock; open the backend on the sync clock instead.
  rig.sim = open_sim(rig.config);
  std::string text;
  ASSERT_TRUE(rig.emulator.init(rig.emulator_can, rig.sim, nullptr, &text)) << text;
  for (int b = 0; b < 2; ++b) {
    int sv[2];
    ASSERT_EQ(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
    const int size = 1 << 20;
    for (int s : sv) setsockopt(s, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
    rig.backend_fd[b] = sv[0];
    rig.emulator_fd[b] = sv[1];
  }
  rig.thread = std::thread([&rig] { rig.emulator.run(rig.emulator_fd, &rig.stop, 0); });
  rig.backend = can_backend_create(rig.can, rig.backend_fd, nullptr, &rig.error);
  ASSERT_NE(rig.backend, nullptr) << rig.error.message;
  ControlLoop loop;
  ASSERT_TRUE(loop.start(rig.handle(), settings, callbacks));
  loop.run(200);
  hal_fault_report report{};
  socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
  EXPECT_EQ(loop.faults(), 0u) << report.last_message;
  EXPECT_EQ(loop.statistics().overruns, 0u);
  // The drives' time: tick k read the answers to SYNC k + 1, sampled at k periods.
  EXPECT_EQ(loop.last_input().timestamp_ns, 199 * 5000000);
  const double q_ref = reference.last_input().arm[HAL_ARM_PSM1].position[0];
  const double q_can = loop.last_input().arm[HAL_ARM_PSM1].position[0];
  EXPECT_NEAR(q_ref, 0.1 * 199 * 0.005, 0.02);  // the servo follows v t
  EXPECT_NEAR(q_can, q_ref, 1e-4);
}

TEST(CanBackend, AnswersLateButInsideTheSynchronousWindowAreWaitedFor) {
  CanRig rig;
  ASSERT_TRUE(rig.open({"delay:all@10+10=1000"})) << rig.error.message;  // 1 ms < the 2.5 ms window
  HoldController hold;
  ControlLoop loop;
  LoopSettings settings;
  settings.rate_hz = rig.config.loop.rate_hz;
  LoopCallbacks callbacks;
  callbacks.context = &hold;
  callbacks.controller = hold_tick;
  ASSERT_TRUE(loop.start(rig.handle(), settings, callbacks));
  loop.run(30);
  hal_fault_report report{};
  socketcan_hal_methods.faults(as_hal_backend(rig.backend), &report);
  EXPECT_EQ(report.latched, 0u) << report.last_message;
  EXPECT_EQ(loop.faults(), 0u);
  EXPECT_EQ(can_backend_stats(rig.backend).stale_axes, 0u);
  settle(rig);
  EXPECT_TRUE(every_arm_powered(rig.emulator.applied()));
}

TEST(CanEmulator, FaultTextsAreCheckedAndNamed) {
  const RunConfig config = hil_config(false);
  CanBackendConfig can;
  std::string error;
  ASSERT_TRUE(can_backend_config_from(config, &can, &error)) << error;
  EmulatorFault f;
  ASSERT_TRUE(sim::parse_emulator_fault("emcy:PSM1.2@400", can, &f, &error)) << error;
  EXPECT_EQ(f.kind, sim::EmulatorFaultKind::kEmcy);
  EXPECT_EQ(f.node, 23);
  EXPECT_EQ(f.at_sync, 400u);
  ASSERT_TRUE(sim::parse_emulator_fault("delay:all@50+5=3000", can, &f, &error)) << error;
  EXPECT_EQ(f.duration_syncs, 5u);
  EXPECT_EQ(f.delay_us, 3000);
  ASSERT_TRUE(sim::parse_emulator_fault("bus_off:vcan1@3", can, &f, &error)) << error;
  EXPECT_EQ(f.bus, 1);
  EXPECT_FALSE(sim::parse_emulator_fault("melt:PSM1.2@4", can, &f, &error));
  EXPECT_NE(error.find("unknown kind 'melt'"), std::string::npos) << error;
  EXPECT_FALSE(sim::parse_emulator_fault("emcy:PSM1.9@4", can, &f, &error));
  EXPECT_NE(error.find("target 'PSM1.9' is not a configured axis"), std::string::npos) << error;
  EXPECT_FALSE(sim::parse_emulator_fault("emcy:IO@4", can, &f, &error));
  EXPECT_NE(error.find("emcy needs a drive (ARM.AXIS)"), std::string::npos) << error;
  EXPECT_FALSE(sim::parse_emulator_fault("bus_off:can9@4", can, &f, &error));
  EXPECT_NE(error.find("'can9' is not one of the configured buses"), std::string::npos) << error;
  EXPECT_FALSE(sim::parse_emulator_fault("drop:all", can, &f, &error));
  EXPECT_NE(error.find("malformed"), std::string::npos) << error;
}
