// The FPGA register-window backend "fpga": the robot as the dVRK's QLA/FPGA boards present it,
// four axes a board (docs/fpga.md: the register map, the conversions, the safety checks).
//
// open() loads the arms' URDFs (joint types, effort limits, gravity for the servo), builds each
// arm's board map and conversions, maps the window (/hal/fpga/device) and refuses, with one line
// naming the board and register: a window too small for the configured boards, a window or board
// reading all ones (absent), a wrong MAP_ID or BOARD_ID, a firmware of another map or older than
// /hal/fpga/firmware_minor. It then writes each board's watchdog period (no kick yet).
//
// read(): one consistent snapshot (the seqlock of fpga_registers.h) of every board in use ->
// actuator positions, velocities, currents -> joint positions, velocities, efforts through the
// coupling; the console pedals; the trocar forces. Then the checks, each a named fault with the
// board and axis in hal_fault_report.last_message:
//   encoder vs potentiometer   |q_enc - q_pot| beyond the tolerance for pot_latency_ms   SENSOR
//   encoder jump               one read to the next beyond the same tolerance            SENSOR
//   current feedback           beyond the axis' limit for current_violations reads       AMPLIFIER
//   amplifier                  fault bit, or off though enabled by a committed post      AMPLIFIER
//   watchdog                   the board's watchdog expired (amplifiers off)             WATCHDOG
//   power                      motor power requested but not good                        POWER
//   safety relay               the emergency-stop chain open                             EMERGENCY_STOP
//   board absent or stopped    BOARD_ID all ones, or its timestamp unchanged for more than
//                              stale_reads reads: read() returns -1                      COMMUNICATION
// A fault of an arm puts that arm in the safe state at once (amplifiers off, zero current,
// motor power off) and its axes read HAL_AXIS_AMPLIFIER_FAULT while the controller asks for them
// (plus ENCODER_FAULT or CURRENT_LIMIT for those causes); a failed read holds every arm safe.
// An arm leaves the safe state when the controller commands it disabled after its cause has gone
// (the post then also asks the boards to clear their latched faults).
//
// write(): the joint servo (hal/fpga/joint_servo.h) for HOLD, POSITION and VELOCITY, efforts for
// EFFORT -> actuator torques (C^T) -> currents, clamped at the axis' limit -> DAC counts; posted
// board by board (CURRENT_CMD 0-3, CONTROL), then every board's WATCHDOG_KICK in board order.
// A command with a non-finite field its mode uses, or an unknown mode, is a protocol error and not
// applied (the previous one stays), as on the simulated backend.
//
// Clock (/hal/fpga/clock): "host" is CLOCK_MONOTONIC and clock_nanosleep (a real box, or an
// emulator running free); "board" reads the bridge clock of the window and waits for it (an
// emulator in lockstep, or any emulator faster than real time), giving up after
// board_clock_timeout_ms of wall time (the next read then finds the boards stopped).
// Nothing in read, write, now_ns, sleep_until or faults allocates.
#pragma once

#include <cstdint>

#include "hal/fpga/fpga_config.h"
#include "hal/fpga/fpga_config.h"
#include "core/model/model.h"
#include "hal/fpga/fpga_arm_map.h"
#include "hal/fpga/fpga_window.h"
#include "hal/fpga/joint_servo.h"
#include "hal/hal.h"

namespace suture::fpga {

// The backend's configuration: /hal/fpga and what it needs of the arms. Plain data; passed to
// hal_methods.open as its backend_config.
struct FpgaBackendConfig {
  FpgaConfig fpga;
  bool arm_present[HAL_ARM_COUNT] = {};
  char urdf[HAL_ARM_COUNT][kConfigPathLength] = {};
  double base_rpy_rad[HAL_ARM_COUNT][3] = {};
  double gravity_mps2[3] = {0.0, 0.0, -9.81};  // world frame
  double control_rate_hz = 1000.0;              // the loop's: the VELOCITY mode's integration step
};

FpgaBackendConfig fpga_backend_config_from(const Config& config, const FpgaConfig& fpga);

// The models and board maps of the present arms, as open() builds them (the emulator uses the
// same). false with one line in *error.
struct FpgaArms {
  bool present[HAL_ARM_COUNT] = {};
  RobotModel model[HAL_ARM_COUNT];
  ArmMap map[HAL_ARM_COUNT];
};
bool build_fpga_arms(const FpgaBackendConfig& config, FpgaArms* arms, std::string* error);

class FpgaBackend {
 public:
  static FpgaBackend* create(const FpgaBackendConfig& config, hal_error* error);
  ~FpgaBackend();
  FpgaBackend(const FpgaBackend&) = delete;
  FpgaBackend& operator=(const FpgaBackend&) = delete;

  int read(hal_input_frame* in);
  int write(const hal_output_frame* out);
  int64_t now_ns();
  void sleep_until(int64_t deadline_ns);
  void faults(hal_fault_report* report);
  // The present arms, every mode on each (the joint servo runs HOLD, POSITION and VELOCITY
  // itself), and the one period VELOCITY integrates over (the loop's).
  void capabilities(hal_capabilities* caps) const;

  // For tests and tools.
  const FpgaArms& arms() const { return arms_; }
  bool arm_held_safe(int arm) const { return arm_[arm].tripped || read_failed_; }
  const Window& window() const { return window_; }

 private:
  struct RawAxis {
    uint32_t encoder, velocity, current, pot;
  };
  struct RawBoard {
    uint32_t id, firmware, status, digital_in, time_lo, time_hi, watchdog_status, aux_status;
    RawAxis axis[kAxesPerBoard];
    uint32_t aux0, aux1;
  };
  struct BoardState {
    int number = -1;
    int arm = -1;            // -1: only the console's inputs
    int first_axis = 0;      // the arm's axis at slot 0
    int axes = 0;            // the arm's axes on this board
    int64_t last_time = -1;  // board timestamp of the previous read
    int stale_reads = 0;
    uint32_t requested_amps = 0;  // slot bits of the latest post
    bool power_requested = false;
    uint32_t posted_kick = 0;     // its kick; the board echoes the last it committed
    uint32_t conditions = 0;  // kBoard* bits at the latest read
  };
  struct ArmState {
    double q_actuator[kArmAxes] = {};       // from the encoders, this read
    double previous_actuator[kArmAxes] = {};
    bool has_previous = false;
    double q[kArmAxes] = {}, qd[kArmAxes] = {};
    int64_t disagree_since[kArmAxes] = {};  // board time; -1: agreeing
    int current_violations[kArmAxes] = {};
    uint32_t axis_conditions[kArmAxes] = {};  // kAxis* bits at the latest read
    bool tripped = false;
    bool condition_active = false;            // some cause of a trip still present
    hal_arm_output command{};
    bool has_command = false;
    JointServo servo;
    ModelWorkspace workspace;
  };

  FpgaBackend() = default;
  bool open(const FpgaBackendConfig& config, hal_error* error);
  bool check_identity(hal_error* error);
  bool read_snapshot(int64_t* clock_ns);
  void event(const char* format, ...) __attribute__((format(printf, 2, 3)));
  void trip(int arm);
  void check_board(BoardState& board, const RawBoard& raw, int64_t time);
  void convert_arm(int arm, int64_t time, hal_arm_input& out);
  void post(const uint16_t (*dac)[kAxesPerBoard], const uint32_t* control);

  FpgaBackendConfig config_;
  FpgaArms arms_;
  Window window_;
  BoardState board_[kMaxBoards];
  RawBoard raw_[kMaxBoards];
  int board_count_ = 0;
  int board_index_[kMaxBoards];  // board number -> index into board_, -1 unused
  ArmState arm_[HAL_ARM_COUNT];
  double period_s_ = 0.001;
  int64_t pot_latency_ns_ = 10000000;
  int64_t board_clock_timeout_ns_ = 100000000;

  uint64_t sequence_ = 0;
  uint32_t kick_ = 0;
  bool read_failed_ = false;
  hal_input_frame last_frame_{};
  uint32_t active_ = 0;
  uint32_t latched_ = 0;
  bool protocol_error_active_ = false;
  uint64_t protocol_errors_ = 0;
  char message_[160] = {};
};

FpgaBackend* fpga_backend(hal_backend* backend);
hal_backend* as_hal_backend(FpgaBackend* backend);

}  // namespace suture::fpga

// The backend's method table, name "fpga"; open() takes a const suture::fpga::FpgaBackendConfig*.
extern "C" const hal_methods fpga_hal_methods;
