// The FPGA backend at the register level: what it refuses at open (a window too small, all ones,
// a foreign map, a wrong board id, another firmware), the round trips through the window in both
// directions checked against counts computed here from the configuration (Eigen for the coupling,
// not the backend's own tables), the seqlock under a racing writer, and no allocation per tick.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "app/config_file.h"
#include "app/run_config.h"
#include "hal/fpga/fpga_backend.h"
#include "hal/fpga/fpga_registers.h"
#include "sim_hal/fpga_emulator/fpga_emulator.h"
#include "test/support/alloc_counter.h"

using namespace suture;
using namespace suture::fpga;

namespace {

std::string window_path(const char* name) {
  struct stat st;
  const std::string dir = stat("/dev/shm", &st) == 0 && S_ISDIR(st.st_mode) ? "/dev/shm" : "/tmp";
  return dir + "/suture-test-fpga-" + std::to_string(getpid()) + "-" + name;
}

RunConfig shipped_config(const std::string& device) {
  RunConfig config;
  ConfigErrors errors;
  EXPECT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors));
  std::snprintf(config.hal.fpga.device, sizeof config.hal.fpga.device, "%s", device.c_str());
  config.hal.fpga.clock = FpgaClock::kBoard;
  config.sim.world = false;
  return config;
}

sim::FpgaEmulatorSetup lockstep_setup(const RunConfig& config) {
  sim::FpgaEmulatorSetup setup = sim::fpga_emulator_setup_from(config);
  setup.lockstep = true;
  setup.unlink_on_close = true;
  return setup;
}

std::string open_error(const RunConfig& config) {
  FpgaBackendConfig backend_config = fpga_backend_config_from(config);
  hal_backend* backend = nullptr;
  hal_error error{};
  if (fpga_hal_methods.open(&backend_config, &backend, &error) == 0) {
    fpga_hal_methods.close(backend);
    return "";
  }
  return error.message;
}

void write_file(const std::string& path, size_t bytes, uint8_t fill) {
  const int fd = open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC, 0600);
  ASSERT_GE(fd, 0);
  std::string data(bytes, static_cast<char>(fill));
  ASSERT_EQ(::write(fd, data.data(), data.size()), static_cast<ssize_t>(bytes));
  close(fd);
}

// A writable view of a window the emulator owns, to poke a register as a broken board would.
struct Poke {
  int fd = -1;
  volatile uint8_t* base = nullptr;
  explicit Poke(const std::string& path) {
    fd = open(path.c_str(), O_RDWR);
    base = static_cast<volatile uint8_t*>(mmap(nullptr, 4096, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0));
  }
  ~Poke() {
    munmap(const_cast<uint8_t*>(base), 4096);
    close(fd);
  }
  uint32_t get(uint32_t offset) const { return load(base, offset); }
  void set(uint32_t offset, uint32_t value) { store(base, offset, value); }
};

// The 8 x 8 actuator-to-joint matrix of an arm, built here from the configuration.
Eigen::MatrixXd coupling_of(const FpgaArmConfig& arm, int axes) {
  Eigen::MatrixXd C = Eigen::MatrixXd::Identity(axes, axes);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) C(arm.coupling_axis + r, arm.coupling_axis + c) = arm.coupling[4 * r + c];
  }
  return C;
}

// The emulator in lockstep on the calling thread, and the backend on the same window.
struct Bench {
  RunConfig config;
  std::unique_ptr<sim::FpgaEmulator> emulator;
  hal_backend* handle = nullptr;
  FpgaBackend* backend = nullptr;

  explicit Bench(const char* name, bool with_world = false) {
    config = shipped_config(window_path(name));
    config.sim.world = with_world;
    std::string error;
    emulator.reset(sim::FpgaEmulator::create(lockstep_setup(config), &error));
    EXPECT_TRUE(emulator) << error;
    FpgaBackendConfig backend_config = fpga_backend_config_from(config);
    hal_error hal_err{};
    EXPECT_EQ(fpga_hal_methods.open(&backend_config, &handle, &hal_err), 0) << hal_err.message;
    backend = fpga_backend(handle);
  }
  ~Bench() {
    if (handle) fpga_hal_methods.close(handle);
  }
};

}  // namespace

// ---------------------------------------------------------------------------------------------
// Refused at open.

TEST(FpgaOpen, RefusesAMissingDevice) {
  const RunConfig config = shipped_config("/nonexistent/suture-fpga");
  const std::string error = open_error(config);
  EXPECT_NE(error.find("/nonexistent/suture-fpga: cannot open the register window"), std::string::npos) << error;
}

TEST(FpgaOpen, RefusesAWindowTooSmallForTheBoards) {
  const std::string path = window_path("small");
  write_file(path, 1024, 0);
  const std::string error = open_error(shipped_config(path));
  unlink(path.c_str());
  // Boards 0-7: a header of 0x100 and 8 slots of 0x100 bytes.
  EXPECT_NE(error.find("holds 1024 bytes, too small: the configured boards need 2304 (0x900)"), std::string::npos)
      << error;
}

TEST(FpgaOpen, RefusesAWindowReadingAllOnes) {
  const std::string path = window_path("ones");
  write_file(path, 4096, 0xFF);
  const std::string error = open_error(shipped_config(path));
  unlink(path.c_str());
  EXPECT_NE(error.find("no board answers: MAP_ID at 0x000 reads all ones"), std::string::npos) << error;
}

TEST(FpgaOpen, RefusesAWindowOfAnotherMap) {
  const std::string path = window_path("zeros");
  write_file(path, 4096, 0);
  const std::string error = open_error(shipped_config(path));
  unlink(path.c_str());
  EXPECT_NE(error.find("MAP_ID at 0x000 reads 0x00000000, expected 0x46504741"), std::string::npos) << error;
}

TEST(FpgaOpen, RefusesAnAbsentBoard) {
  RunConfig config = shipped_config(window_path("absent"));
  RunConfig emulated = config;
  emulated.arms[HAL_ARM_PSM2].present = false;  // boards 6 and 7 are not there
  std::string error;
  std::unique_ptr<sim::FpgaEmulator> emulator(sim::FpgaEmulator::create(lockstep_setup(emulated), &error));
  ASSERT_TRUE(emulator) << error;
  error = open_error(config);
  EXPECT_NE(error.find("board 6 (PSM2 axes 0-3) absent: BOARD_ID at 0x700 reads all ones"), std::string::npos)
      << error;
}

TEST(FpgaOpen, RefusesAWrongBoardId) {
  const RunConfig config = shipped_config(window_path("id"));
  std::string error;
  std::unique_ptr<sim::FpgaEmulator> emulator(sim::FpgaEmulator::create(lockstep_setup(config), &error));
  ASSERT_TRUE(emulator) << error;
  {
    Poke poke(config.hal.fpga.device);
    EXPECT_EQ(poke.get(board_offset(3) + kRegBoardId), 0x514C4103u);
    poke.set(board_offset(3) + kRegBoardId, 0x514C4105u);  // rotary switch set to 5
  }
  error = open_error(config);
  EXPECT_NE(error.find("board 3 (MTML axes 4-7): BOARD_ID at 0x400 reads 0x514C4105, expected 0x514C4103"),
            std::string::npos)
      << error;
}

TEST(FpgaOpen, RefusesAnotherFirmwareMajorAndAnOlderMinor) {
  const RunConfig config = shipped_config(window_path("firmware"));
  sim::FpgaEmulatorSetup setup = lockstep_setup(config);
  setup.firmware = firmware_word(2, 0);
  std::string error;
  {
    std::unique_ptr<sim::FpgaEmulator> emulator(sim::FpgaEmulator::create(setup, &error));
    ASSERT_TRUE(emulator) << error;
    error = open_error(config);
    EXPECT_NE(error.find("board 0 (MTMR axes 0-3): firmware 2.0 (FIRMWARE at 0x104) implements another register map"),
              std::string::npos)
        << error;
  }
  setup.firmware = firmware_word(1, 2);
  RunConfig newer = config;
  newer.hal.fpga.firmware_minor = 3;
  std::unique_ptr<sim::FpgaEmulator> emulator(sim::FpgaEmulator::create(setup, &error));
  ASSERT_TRUE(emulator) << error;
  error = open_error(newer);
  EXPECT_NE(error.find("firmware 1.2 (FIRMWARE at 0x104) is older than 1.3 (/hal/fpga/firmware_minor)"),
            std::string::npos)
      << error;
  EXPECT_EQ(open_error(config), "");  // 1.2 against the default minimum 1.0
}

TEST(FpgaOpen, RefusesBadConversionsWithTheirKey) {
  RunConfig config = shipped_config(window_path("conv"));
  config.hal.fpga.arms[HAL_ARM_PSM1].coupling[0] = 0.0;  // the roll row becomes zero: singular
  EXPECT_NE(open_error(config).find("/hal/fpga/arms/PSM1/coupling: the block is singular"), std::string::npos);
  config = shipped_config(window_path("conv"));
  config.hal.fpga.arms[HAL_ARM_MTML].boards[0] = 1;  // MTMR's
  EXPECT_NE(open_error(config).find("/hal/fpga/arms/MTML/boards: board 1 already carries MTMR's axes"),
            std::string::npos);
  config = shipped_config(window_path("conv"));
  config.hal.fpga.arms[HAL_ARM_PSM2].boards[1] = 2.5;
  EXPECT_NE(open_error(config).find("/hal/fpga/arms/PSM2/boards/1: 2.5 is not a board number"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Round trips.

// The simulated state -> registers: each count equals the one computed here from the
// configuration; the backend's reading equals the simulated joints within the count.
TEST(FpgaRoundTrip, SnapshotRegistersAndTheBackendReadingMatchTheSimulatedArms) {
  Bench bench("snapshot");
  sim::SimBackend& sim = bench.emulator->sim();
  // Off-zero joints everywhere, so that every coupling term shows.
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    const int n = sim.arm(a).dof();
    JointVector q(n), qd(n);
    for (int i = 0; i < n; ++i) {
      q[i] = 0.02 * (i + 1) * (a % 2 ? -1.0 : 1.0) + (a >= 2 && i == 2 ? 0.1 : 0.0);
      if (i == n - 1) q[i] = std::fabs(q[i]);  // gripper and jaw: inside their limits
      qd[i] = 0.01 * (i + 1);
    }
    sim.set_arm_state(a, q, qd);
  }
  bench.emulator->republish();
  hal_input_frame in;
  ASSERT_EQ(fpga_hal_methods.read(bench.handle, &in), 0);

  Poke poke(bench.config.hal.fpga.device);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    const FpgaArmConfig& arm = bench.config.hal.fpga.arms[a];
    const int n = sim.arm(a).dof();
    const Eigen::MatrixXd C = coupling_of(arm, n);
    const Eigen::VectorXd q_actuator = C.inverse() * sim.arm(a).position().cast<double>();
    const Eigen::VectorXd qd_actuator = C.inverse() * sim.arm(a).velocity().cast<double>();
    for (int i = 0; i < n; ++i) {
      const int board = static_cast<int>(arm.boards[i / 4]);
      const uint32_t base = board_offset(board) + 0x20 + 0x10 * (i % 4);
      const int32_t encoder = static_cast<int32_t>(poke.get(base + 0x0));
      EXPECT_NEAR(encoder, q_actuator[i] * arm.encoder_counts_per_unit[i], 0.5) << arm_name(a) << " axis " << i;
      const int32_t velocity = static_cast<int32_t>(poke.get(base + 0x4));
      EXPECT_NEAR(velocity, qd_actuator[i] * arm.encoder_counts_per_unit[i] * 256.0, 0.5) << arm_name(a) << " " << i;
      const double pot = poke.get(base + 0xC) & 0xFFFF;
      EXPECT_NEAR(pot, arm.pot_offset_counts[i] + q_actuator[i] * arm.pot_counts_per_unit[i], 0.5);
      // Through the backend: the joint position within what one count of each actuator makes.
      double resolution = 0.0;
      for (int k = 0; k < n; ++k) resolution += std::fabs(C(i, k)) * 0.5 / arm.encoder_counts_per_unit[k];
      EXPECT_NEAR(in.arm[a].position[i], sim.arm(a).position()[i], resolution + 1e-12) << arm_name(a) << " " << i;
      EXPECT_EQ(in.arm[a].axis_status[i], 0u) << arm_name(a) << " " << i;
    }
  }
  // The insertion axis of PSM1 (board 4, slot 2): 2e6 counts per metre, no coupling.
  EXPECT_EQ(static_cast<int32_t>(poke.get(0x500 + 0x20 + 0x20)),
            static_cast<int32_t>(std::llround(sim.arm(HAL_ARM_PSM1).position()[2] * 2.0e6)));
  // Identity and clock.
  EXPECT_EQ(poke.get(0x000), 0x46504741u);
  EXPECT_EQ(poke.get(0x008), 8u);
  EXPECT_EQ(in.timestamp_ns, 0);
}

// Commands -> registers -> the simulated arm: EFFORT commands arrive as the efforts the DAC
// counts computed here give, and the measured effort reads back as the same.
TEST(FpgaRoundTrip, EffortCommandsReachTheSimulatedArmsThroughTheDacs) {
  Bench bench("effort");
  hal_input_frame in;
  ASSERT_EQ(fpga_hal_methods.read(bench.handle, &in), 0);
  hal_output_frame out;
  std::memset(&out, 0, sizeof out);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    out.arm[a].mode = HAL_MODE_EFFORT;
    out.arm[a].amplifier_enable = 1;
    // Below every URDF effort limit (the MTM wrist roll's is 0.023 N m): nothing saturates.
    for (int i = 0; i < 7; ++i) out.arm[a].effort[i] = 0.003 * (i + 1) * (a % 2 ? -1.0 : 1.0);
  }
  ASSERT_EQ(fpga_hal_methods.write(bench.handle, &out), 0);

  // What was posted, read back from the window before the emulator commits it.
  Poke poke(bench.config.hal.fpga.device);
  Eigen::VectorXd applied[HAL_ARM_COUNT];
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    const FpgaArmConfig& arm = bench.config.hal.fpga.arms[a];
    const int n = bench.emulator->sim().arm(a).dof();
    const Eigen::MatrixXd C = coupling_of(arm, n);
    Eigen::VectorXd tau(n);
    for (int i = 0; i < n; ++i) tau[i] = out.arm[a].effort[i];
    const Eigen::VectorXd torque_actuator = C.transpose() * tau;
    Eigen::VectorXd torque_from_dac(n);
    for (int i = 0; i < n; ++i) {
      const uint32_t base = board_offset(static_cast<int>(arm.boards[i / 4]));
      const uint32_t dac = poke.get(base + 0x80 + 4 * (i % 4));
      const uint32_t control = poke.get(base + 0x90);
      if (arm.current_limit_A[i] == 0.0) {  // the MTM gripper: no motor, never enabled
        EXPECT_EQ(dac, 0x8000u);
        EXPECT_EQ(control & (1u << (8 + i % 4)), 0u);
        torque_from_dac[i] = 0.0;
        continue;
      }
      const double amperes = torque_actuator[i] / arm.torque_constant[i];
      EXPECT_NEAR(static_cast<double>(dac), 32768.0 + amperes * arm.dac_counts_per_A[i], 0.5) << arm_name(a) << " " << i;
      EXPECT_NE(control & (1u << (8 + i % 4)), 0u) << "amplifier enable";
      EXPECT_NE(control & 1u, 0u) << "power request";
      torque_from_dac[i] = (static_cast<double>(dac) - 32768.0) / arm.dac_counts_per_A[i] * arm.torque_constant[i];
    }
    applied[a] = C.transpose().inverse() * torque_from_dac;
    // Every board of the arm got the same, new kick.
    EXPECT_EQ(poke.get(board_offset(static_cast<int>(arm.boards[0])) + 0x98),
              poke.get(board_offset(static_cast<int>(arm.boards[1])) + 0x98));
  }
  ASSERT_TRUE(bench.emulator->try_lockstep_cycle());
  EXPECT_EQ(bench.emulator->now_ns(), 1000000);
  ASSERT_EQ(fpga_hal_methods.read(bench.handle, &in), 0);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    const sim::ArmSim& arm = bench.emulator->sim().arm(a);
    EXPECT_EQ(arm.active_mode(), HAL_MODE_EFFORT) << arm_name(a);
    for (int i = 0; i < arm.dof(); ++i) {
      if (bench.config.hal.fpga.arms[a].current_limit_A[i] == 0.0) continue;
      EXPECT_NEAR(arm.actuator_effort()[i], applied[a][i], 1e-9) << arm_name(a) << " " << i;
      // Within a DAC count of what was asked, and read back through the current feedback.
      EXPECT_NEAR(arm.actuator_effort()[i], out.arm[a].effort[i], 1e-3) << arm_name(a) << " " << i;
      EXPECT_NEAR(in.arm[a].effort[i], arm.actuator_effort()[i], 1e-3) << arm_name(a) << " " << i;
    }
  }
}

TEST(FpgaRoundTrip, ConsolePedalsAndTrocarForcesArriveThroughTheirRegisters) {
  Bench bench("console", /*with_world=*/true);
  sim::SimBackend& sim = bench.emulator->sim();
  sim.scripted_operator().press(sim::Pedal::kCoag);
  sim.scripted_operator().press(sim::Pedal::kClutch);
  bench.emulator->advance(2000000);  // the trocar sensors sample in the world's steps
  hal_input_frame in;
  ASSERT_EQ(fpga_hal_methods.read(bench.handle, &in), 0);
  EXPECT_EQ(in.console.coag, 1);
  EXPECT_EQ(in.console.clutch, 1);
  EXPECT_EQ(in.console.bicoag, 0);
  Poke poke(bench.config.hal.fpga.device);
  EXPECT_EQ(poke.get(0x100 + 0x0C) & (1u << 21 | 1u << 16), 1u << 21 | 1u << 16);
  for (int p = 0; p < 2; ++p) {
    const sim::TrocarReading truth = sim.world()->trocar(p);
    EXPECT_EQ(in.trocar[p].valid, truth.valid ? 1 : 0);
    EXPECT_NEAR(in.trocar[p].force[0], truth.force[0], 0.5e-5);
    EXPECT_NEAR(in.trocar[p].force[1], truth.force[1], 0.5e-5);
  }
}

// ---------------------------------------------------------------------------------------------
// The seqlock.

// The emulator publishing as fast as it can on its own thread; a reader using the map's protocol
// (even sequence, copy, same sequence) never sees two boards of different samples, and the
// backend's reads all succeed. The reader must also have had to retry: the race was real.
TEST(FpgaSnapshot, TheSequenceCounterGivesConsistentCopiesUnderARacingWriter) {
  RunConfig config = shipped_config(window_path("seqlock"));
  sim::FpgaEmulatorSetup setup = lockstep_setup(config);
  setup.lockstep = false;
  setup.update_hz = 100000;
  std::string error;
  std::unique_ptr<sim::FpgaEmulator> emulator(sim::FpgaEmulator::create(setup, &error));
  ASSERT_TRUE(emulator) << error;
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    while (!stop.load()) emulator->republish();
  });
  Poke poke(config.hal.fpga.device);
  int consistent = 0, retries = 0, torn = 0;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while ((consistent < 20000 || retries < 100) && std::chrono::steady_clock::now() < give_up) {
    const uint32_t before = load_acquire(poke.base, kRegSnapshotSeq);
    if (before & 1u) {
      ++retries;
      continue;
    }
    uint32_t times[8];
    for (int b = 0; b < 8; ++b) times[b] = load(poke.base, board_offset(b) + kRegTimeLo);
    const uint32_t clock = load(poke.base, kRegClockLo);
    fence_acquire();
    if (load(poke.base, kRegSnapshotSeq) != before) {
      ++retries;
      continue;
    }
    ++consistent;
    for (int b = 0; b < 8; ++b) torn += times[b] != clock;
  }
  stop.store(true);
  writer.join();
  EXPECT_EQ(torn, 0);
  EXPECT_GT(retries, 0) << "the writer never raced the reader";
}

// ---------------------------------------------------------------------------------------------
// No allocation on the tick.

TEST(FpgaBackend, ReadAndWriteDoNotAllocate) {
  Bench bench("alloc");
  hal_input_frame in;
  hal_output_frame out;
  std::memset(&out, 0, sizeof out);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    out.arm[a].mode = a < 2 ? HAL_MODE_EFFORT : HAL_MODE_POSITION;
    out.arm[a].amplifier_enable = 1;
  }
  uint64_t allocations = 0;
  for (int k = 0; k < 500; ++k) {
    {
      const test_support::AllocationScope scope;
      ASSERT_EQ(fpga_hal_methods.read(bench.handle, &in), 0);
      for (int a = 2; a < HAL_ARM_COUNT; ++a) {
        for (int i = 0; i < 7; ++i) out.arm[a].position[i] = in.arm[a].position[i];
      }
      ASSERT_EQ(fpga_hal_methods.write(bench.handle, &out), 0);
      fpga_hal_methods.now_ns(bench.handle);
      hal_fault_report report;
      fpga_hal_methods.faults(bench.handle, &report);
      allocations += scope.allocations();
    }
    ASSERT_TRUE(bench.emulator->try_lockstep_cycle());
  }
  hal_fault_report report;
  fpga_hal_methods.faults(bench.handle, &report);
  EXPECT_EQ(report.latched, 0u) << report.last_message;
  if (test_support::allocation_counting_active()) {
    EXPECT_EQ(allocations, 0u);
  }
}
