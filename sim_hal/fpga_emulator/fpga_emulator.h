// The FPGA emulator: owns a register window (hal/fpga/fpga_registers.h, docs/fpga.md) and plays
// the boards behind it, backed by the simulated arms of the sim backend (sim_hal/sim_backend.h;
// no physics of its own). A thread for tests, the `suture fpga-emulator` process for users.
//
// What a board does, each cycle:
//   commit    a WATCHDOG_KICK different from the last one commits the board's CURRENT_CMD and
//             CONTROL (and reads WATCHDOG_PERIOD) and restarts its watchdog; CLEAR_FAULTS clears
//             the latched faults whose cause has gone
//   enforce   the watchdog: no kick for longer than the period -> WATCHDOG_EXPIRED (latched),
//             every amplifier of the board off; injected power loss and amplifier faults
//   drive     per arm: the currents of the enabled amplifiers -> actuator torques (torque
//             constant) -> joint efforts (C^-T) -> the simulated arm in HAL_MODE_EFFORT; with no
//             amplifier on, HAL_MODE_DISABLED (brakes where the arm has them)
//   simulate  the sim backend advances (its own sub-steps)
//   publish   the simulated state -> actuator positions (C^-1), velocities, currents (C^T, the
//             torque constant) -> encoder counts, velocities, ADC counts, potentiometers; limit
//             switches (joint beyond its URDF limit), the console pedals on the console board,
//             the trocar forces on each PSM's first board; all under the snapshot seqlock
//
// Pacing: lockstep (every board kicked -> one control period, so a controller on the board clock
// runs exactly in step with the simulation, as on the sim backend), or free-running at
// update_hz against the wall clock. advance() moves time with no controller at all (the
// watchdog test). The emulator uses the same /hal/fpga configuration as the backend.
//
// Faults it can inject (FpgaFaultSpec), active for start <= t < start + duration:
//   stop_updating     board (or -1: all): its read registers are no longer refreshed
//   flip_encoder      board, slot: the encoder count reads with bit `bit` inverted
//   pot_disagreement  board, slot: the potentiometer reads `offset` actuator units off
//   power_loss        board (or -1: all): motor power drops; POWER_FAULT latched, amplifiers off
//   amplifier_fault   board, slot: AMP_FAULT latched, that amplifier off
//   current_runaway   board, slot: the current feedback reads full scale
//   safety_relay_open board (or -1: all): the emergency-stop chain opens; SAFETY_RELAY reads
//                     open and the chain cuts every amplifier of the board while it lasts
// Threading: create(), inject() and the accessors may be called from any thread; the
// simulation (sim()) belongs to whoever holds lock(). In lockstep the emulator touches it only
// after a complete post, so between the controller's ticks it is idle; the controller learns
// that through the register window (the clock it waits for), which the emulator and the backend
// map at different addresses, so ThreadSanitizer does not see that ordering. A test that reads
// the simulation after its ticks takes lock() once first (test_fpga_scenarios' run_ms).
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include "core/config/config.h"
#include "hal/fpga/fpga_backend.h"
#include "hal/fpga/fpga_window.h"
#include "sim_hal/sim_backend.h"

namespace suture::sim {

enum class FpgaFaultKind : uint8_t {
  kStopUpdating,
  kFlipEncoder,
  kPotDisagreement,
  kPowerLoss,
  kAmplifierFault,
  kCurrentRunaway,
  kSafetyRelayOpen,  // appended: the names are the text interface
  kCount
};
const char* fpga_fault_name(FpgaFaultKind kind);
bool fpga_fault_from_name(const char* name, FpgaFaultKind* kind);

struct FpgaFaultSpec {
  FpgaFaultKind kind = FpgaFaultKind::kStopUpdating;
  int board = -1;            // -1: every board (stop_updating, power_loss only)
  int slot = -1;             // axis slot 0-3 (encoder, potentiometer, amplifier, current faults)
  int64_t start_ns = 0;      // emulator time
  int64_t duration_ns = 0;   // <= 0: until cleared
  int bit = 14;              // flip_encoder
  double offset = 0.2;       // pot_disagreement, actuator rad or m
};

struct FpgaEmulatorSetup {
  fpga::FpgaBackendConfig boards;  // window path, arms, boards, conversions (the backend's)
  SimBackendConfig sim;            // the simulated arms (its watchdog is replaced by the boards')
  bool lockstep = false;
  double update_hz = 4000.0;       // free-running refresh rate
  uint32_t firmware = fpga::firmware_word(fpga::kFirmwareMajor, 2);
  bool unlink_on_close = false;    // remove the window file when the emulator goes
};
// From a configuration: /hal/fpga, the arms, /sim and /world (with the world if /sim/world).
FpgaEmulatorSetup fpga_emulator_setup_from(const Config& config);

class FpgaEmulator {
 public:
  static FpgaEmulator* create(const FpgaEmulatorSetup& setup, std::string* error);
  // Stops the thread, then every register of the window reads all ones (the boards are gone).
  ~FpgaEmulator();
  FpgaEmulator(const FpgaEmulator&) = delete;
  FpgaEmulator& operator=(const FpgaEmulator&) = delete;

  // Driving it from the caller's thread (not while the thread runs).
  // Lockstep: when every board has been kicked since the last cycle, commits, runs one control
  // period and publishes; returns whether it did.
  bool try_lockstep_cycle();
  // Runs dt_ns with no controller: commits whatever kicks arrive, steps at its update step
  // (lockstep: the control period), enforces the watchdogs, publishes each step.
  void advance(int64_t dt_ns);
  // Samples the simulation again at the current time and publishes (after set-up changes such
  // as SimBackend::set_arm_state or an operator action, so the next read shows them).
  void republish();

  // The thread: lockstep or free-running as set up.
  bool start();
  void stop();
  std::mutex& lock() { return mutex_; }

  SimBackend& sim() { return *sim_; }
  int64_t now_ns() const { return now_.load(std::memory_order_acquire); }
  uint64_t cycles() const { return cycles_.load(std::memory_order_acquire); }
  int64_t period_ns() const { return period_ns_; }
  const char* window_path() const { return setup_.boards.fpga.device; }
  const fpga::FpgaArms& arms() const { return arms_; }

  // Returns the fault's id (>= 0), or -1 with *error (unknown board or slot, full).
  int inject(const FpgaFaultSpec& spec, std::string* error);
  void clear_faults();
  // Where an arm's axis is: board number and slot. false for an absent arm or axis.
  bool locate(int arm, int axis, int* board, int* slot) const;

  // The boards' state (what their STATUS register says).
  bool amplifier_enabled(int board, int slot) const;
  bool any_amplifier_enabled(int arm) const;
  bool watchdog_expired(int board) const;
  bool power_good(int board) const;

 private:
  struct Board {
    bool present = false;
    int arm = -1;
    int first_axis = 0;
    int axes = 0;
    uint32_t kick_seen = 0;
    uint16_t dac[fpga::kAxesPerBoard] = {};
    uint32_t control = 0;
    uint32_t watchdog_period_us = 0;
    bool watchdog_armed = false;
    int64_t last_kick_ns = 0;
    bool watchdog_expired = false;
    bool power_good = false;
    bool power_fault = false;
    bool relay_open = false;    // the emergency-stop chain (injected), not latched
    bool amp_enabled[fpga::kAxesPerBoard] = {};
    bool amp_fault[fpga::kAxesPerBoard] = {};
  };
  struct Fault {
    FpgaFaultSpec spec;
    bool in_use = false;
  };
  static constexpr int kFaultCapacity = 32;

  FpgaEmulator() = default;
  bool open(const FpgaEmulatorSetup& setup, std::string* error);
  bool kicked(int board) const;
  void commit(int board);
  void enforce(int board, int64_t t);
  void update_outputs(Board& b);
  void drive_arms();
  void step(int64_t dt_ns);
  void publish();
  bool fault_active(FpgaFaultKind kind, int board, int slot, int64_t t, const FpgaFaultSpec** spec = nullptr) const;
  void run_thread();

  FpgaEmulatorSetup setup_;
  fpga::FpgaArms arms_;
  fpga::Window window_;
  SimBackend* sim_ = nullptr;
  Board boards_[fpga::kMaxBoards];
  int slots_ = 0;
  int console_board_ = 0;
  int64_t period_ns_ = 1000000;
  int64_t update_ns_ = 250000;
  std::atomic<int64_t> now_{0};
  std::atomic<uint64_t> cycles_{0};
  uint32_t sequence_ = 0;
  Fault faults_[kFaultCapacity];
  int fault_count_ = 0;

  mutable std::mutex mutex_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  bool running_ = false;
};

}  // namespace suture::sim
