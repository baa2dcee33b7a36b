// The FPGA backend's configuration, /hal/fpga/... of the run's file: the register window, the
// safety limits, each arm's boards and calibration, and the emulator's settings (docs/fpga.md).
// fpga_backend.h turns it and the core's Config into the backend's own FpgaBackendConfig.
#pragma once

#include <cstdint>

#include "core/config/config.h"

namespace suture {

// The FPGA register-window backend (hal/fpga/, docs/fpga.md) and its emulator (sim_hal/fpga_emulator/).
enum class FpgaClock : int32_t { kHost = 0, kBoard = 1 };  // "host", "board"

// One arm's boards and the conversions between register counts and SI units. Axis i of the arm
// is axis i % 4 of board boards[i / 4]. "Unit" is the actuator's: rad, or m for a prismatic one.
struct FpgaArmConfig {
  double boards[2] = {0.0, 0.0};                 // board numbers (integers)
  double encoder_counts_per_unit[8] = {};        // counts per actuator rad or m
  double pot_counts_per_unit[8] = {};            // ADC counts per actuator rad or m
  double pot_offset_counts[8] = {};              // ADC counts at actuator position 0
  double dac_counts_per_A[8] = {};               // current command and feedback scale
  double torque_constant[8] = {};                // actuator N m/A (or N/A), gear included
  double current_limit_A[8] = {};                // 0: an axis without a motor (the MTM gripper)
  int coupling_axis = 0;                         // first axis of the 4x4 coupling block
  double coupling[16] = {};                      // actuator-to-joint positions, row-major block
  double servo_kp[8] = {};                       // the backend's joint servo (HOLD, POSITION, VELOCITY)
  double servo_kd[8] = {};
  bool servo_gravity = true;                     // add g(q) of the arm's model in servo modes
};

// The shipped defaults of a master (MTM) or a patient-side arm (PSM) on boards b0 and b1.
constexpr FpgaArmConfig fpga_arm_defaults(bool master, double b0, double b1) {
  FpgaArmConfig c;
  c.boards[0] = b0;
  c.boards[1] = b1;
  const double mtm_encoder[8] = {40000, 40000, 40000, 20000, 20000, 20000, 10000, 10000};
  const double psm_encoder[8] = {60000, 60000, 2000000, 10000, 10000, 10000, 10000, 10000};
  const double mtm_kt[8] = {0.6, 1.5, 0.6, 0.1, 0.03, 0.03, 0.01, 0};
  const double psm_kt[8] = {1, 1, 3, 0.2, 0.2, 0.2, 0.2, 0};
  const double mtm_kp[8] = {40, 60, 40, 2, 1, 1, 0.05, 0};
  const double mtm_kd[8] = {3, 5, 3, 0.04, 0.03, 0.02, 0.001, 0};
  const double psm_kp[8] = {120, 120, 6000, 6, 6, 6, 6, 0};
  const double psm_kd[8] = {6, 5, 200, 0.09, 0.09, 0.09, 0.09, 0};
  const double mtm_coupling[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, -1, 1, 0, 0, 0.6697, -0.6697, 1};
  const double psm_coupling[16] = {-1.5632, 0, 0, 0, 0, 1.0186, 0, 0, 0, -0.8306, 0.6089, 0.6089, 0, 0, -1.2177, 1.2177};
  for (int i = 0; i < 8; ++i) {
    c.encoder_counts_per_unit[i] = master ? mtm_encoder[i] : psm_encoder[i];
    c.pot_counts_per_unit[i] = !master && i == 2 ? 200000 : 3000;
    c.pot_offset_counts[i] = !master && i == 2 ? 8192 : 32768;
    c.dac_counts_per_A[i] = 5242.88;
    c.torque_constant[i] = master ? mtm_kt[i] : psm_kt[i];
    c.current_limit_A[i] = i == 7 ? 0 : 5;
    c.servo_kp[i] = master ? mtm_kp[i] : psm_kp[i];
    c.servo_kd[i] = master ? mtm_kd[i] : psm_kd[i];
  }
  c.coupling_axis = master ? 0 : 3;
  for (int k = 0; k < 16; ++k) c.coupling[k] = master ? mtm_coupling[k] : psm_coupling[k];
  c.servo_gravity = true;
  return c;
}

struct FpgaEmulatorConfig {
  bool lockstep = false;        // advance one control period per complete command post
  double update_hz = 4000.0;    // free-running: how often the boards refresh their registers
};

struct FpgaConfig {
  char device[kConfigPathLength] = "/dev/shm/suture-fpga";  // UIO device, file or shm object
  FpgaClock clock = FpgaClock::kHost;
  int firmware_minor = 0;            // lowest firmware minor version accepted
  double watchdog_ms = 30.0;
  double board_clock_timeout_ms = 100.0;
  int stale_reads = 2;               // reads of an unchanged board timestamp tolerated
  double pot_tolerance_rad = 0.0872664626;  // 5 deg
  double pot_tolerance_m = 0.005;
  double pot_latency_ms = 10.0;
  int current_violations = 100;      // consecutive reads beyond the current limit that trip
  int console_board = 0;             // the board whose digital inputs carry the pedals
  FpgaArmConfig arms[kArmCount] = {fpga_arm_defaults(true, 0, 1), fpga_arm_defaults(true, 2, 3),
                                   fpga_arm_defaults(false, 4, 5), fpga_arm_defaults(false, 6, 7)};
  FpgaEmulatorConfig emulator;
};

// The section's rows (paths below its prefix; app/backends.cpp binds them in the backend's row).
ConfigRows<FpgaConfig> fpga_config_rows();

}  // namespace suture
