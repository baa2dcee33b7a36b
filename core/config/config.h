// The core's configuration: a JSON file read once at start-up into a plain struct.
//
// The table engine (config_table.h: rows, sections, the parser in config_parser.cpp, the
// messages in config_messages.cpp, the Markdown generator in config_markdown.cpp) reads the file;
// the core's rows are kKeys in config_keys.cpp: a key's JSON-pointer path, type, default or
// requirement, range, unit and a one-line doc. print_config_keys_markdown() prints the table for
// docs/configuration.md (a unit test keeps the two equal). Reading the file is the app's
// (app/config_file.h, load_config): core/ does no file I/O.
//
// Config is plain data (fixed-size char arrays, no pointers, no heap), so it can be copied into
// the real-time side as it is. Parsing allocates: start-up only.
//
// Adding a key: add a field below (with the same default as the table) and one row to kKeys
// in config_keys.cpp, then regenerate docs/configuration.md (see that file). A new section such as
// /assist/... is just rows whose paths start with /assist/ and a nested struct here.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "core/config/config_table.h"
#include "hal/hal.h"

namespace suture {

constexpr int kConfigPathLength = 256;   // file paths, NUL included
constexpr int kConfigNameLength = 64;    // frame names and other short strings, NUL included

// ---------------------------------------------------------------------------------------------
// The arms. Index into Config::arms with these; the order is fixed.
enum class ArmId : int32_t { kMTMR = 0, kMTML = 1, kPSM1 = 2, kPSM2 = 3 };
constexpr int kArmCount = 4;
// "MTMR", "MTML", "PSM1", "PSM2"; "?" out of range (the HAL's one table of arm names).
inline const char* arm_name(int arm) { return hal_arm_name(arm); }
inline bool arm_is_master(int arm) { return arm == 0 || arm == 1; }

// ---------------------------------------------------------------------------------------------
// The struct. Defaults here equal the table's (a test checks it); enum fields are 32-bit.
enum class HalBackend : int32_t { kSim = 0, kSocketCan = 1, kFpga = 2 };
// "sim", "socketcan", "fpga": the spellings used in the file.
const char* hal_backend_name(HalBackend backend);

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

// /hal/socketcan/...: the CAN drives (hal/socketcan/socketcan_backend.h turns it into the
// backend's own configuration). Per-axis arrays hold HAL_MAX_AXES entries; a PSM uses 7.
enum class CanSlaveMode : int32_t { kPosition = 0, kVelocity = 1 };  // CSP or CSV for the PSMs
// The backend's clock: the wall clock (CLOCK_MONOTONIC, real time), or the drives' SYNC count
// (lockstep: one period per SYNC, as fast as the drives answer; for emulation on slow CPUs).
enum class CanClockSource : int32_t { kMonotonic = 0, kSync = 1 };
// The cyclic frames: classic CAN (one 8-byte PDO per axis) or CAN FD (one packed frame per arm,
// docs/can.md); the event frames (NMT, SDO, heartbeat, EMCY, status- and controlword) stay classic.
enum class CanFrameFormat : int32_t { kClassic = 0, kFd = 1 };
constexpr int kCanInterfaceLength = 16;  // IFNAMSIZ

struct CanArmConfig {
  char interface[kCanInterfaceLength] = "vcan0";
  int first_node = 1;                 // axis i is node first_node + i
  double counts_per_unit[8] = {};     // encoder counts per rad or m
  double velocity_lsb[8] = {};        // rad/s or m/s per bit of the 16-bit velocity
  double torque_per_amp[8] = {};      // N m/A or N/A through the coupling
  double current_lsb_A = 1e-4;        // A per bit of the 16-bit current (actual and target)
};

struct SocketCanConfig {
  int bitrate_bps = 1000000;          // classic: the bus; CAN FD: the nominal (arbitration) rate
  CanFrameFormat frame_format = CanFrameFormat::kClassic;
  int fd_data_bitrate_bps = 5000000;  // CAN FD data phase (with bit-rate switching)
  bool fd_bit_rate_switch = true;     // false: the data phase runs at the nominal rate too
  CanSlaveMode slave_mode = CanSlaveMode::kPosition;
  int heartbeat_period_ms = 100;
  int heartbeat_timeout_ms = 350;
  int pdo_timeout_periods = 3;
  double read_deadline_fraction = 0.5;
  int startup_timeout_ms = 2000;
  CanClockSource clock = CanClockSource::kMonotonic;
  int sync_read_timeout_ms = 1000;
  CanArmConfig arms[4] = {
      {"vcan0", 1, {1e6, 1e6, 1e6, 1e6, 1e6, 1e6, 1e6, 1e6}, {5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 1e-3},
       {1.0, 1.6, 1.0, 0.16, 0.05, 0.05, 0.012, 0.012}, 1e-4},
      {"vcan1", 11, {1e6, 1e6, 1e6, 1e6, 1e6, 1e6, 1e6, 1e6}, {5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 1e-3},
       {1.0, 1.6, 1.0, 0.16, 0.05, 0.05, 0.012, 0.012}, 1e-4},
      {"vcan0", 21, {1e6, 1e6, 1e7, 1e6, 1e6, 1e6, 1e6, 1e6}, {5e-4, 5e-4, 2e-5, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4},
       {1.8, 1.8, 5.0, 0.16, 0.16, 0.16, 0.16, 0.16}, 1e-4},
      {"vcan1", 31, {1e6, 1e6, 1e7, 1e6, 1e6, 1e6, 1e6, 1e6}, {5e-4, 5e-4, 2e-5, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4},
       {1.8, 1.8, 5.0, 0.16, 0.16, 0.16, 0.16, 0.16}, 1e-4}};
  char io_interface[kCanInterfaceLength] = "vcan0";
  int io_node = 41;
  int trocar_node[2] = {42, 43};      // on the bus of PSM1, PSM2
  double trocar_force_lsb_N = 0.001;
};

struct HalConfig {
  HalBackend backend = HalBackend::kSim;
  FpgaConfig fpga;
  SocketCanConfig socketcan;
};

// The collision monitor's forbidden regions (core/safety/collision_monitor.h): the table, a
// half-space, and the phantom, a box; the controller's own, never the simulator's.
struct CollisionTableConfig {
  bool enabled = true;
  double point_m[3] = {0.0, 0.0, -0.15};    // a point of the table top, world
  double normal[3] = {0.0, 0.0, 1.0};       // out of the table, unit
  char parts[kConfigNameLength] = "all";
};
struct CollisionPhantomConfig {
  bool enabled = true;
  double center_m[3] = {0.0, 0.0, -0.135};  // the simulated phantom's default block
  double half_extents_m[3] = {0.04, 0.04, 0.015};
  double rpy_rad[3] = {0.0, 0.0, 0.0};
  // The stitch's zone, open through the box (core/assist/assist_controller.cpp places it).
  double opening_half_width_m = 0.03;
  char parts[kConfigNameLength] = "shaft";
};
struct CollisionConfig {
  // Off until the study's hand-over clears it (docs/ARCHITECTURE.md "Collision monitor").
  bool enabled = false;
  double margin_m = 0.003;
  double hard_limit_m = 0.001;
  CollisionTableConfig table;
  CollisionPhantomConfig phantom;
};

// Physical bounds of received messages and the master's joint-limit guard (core/safety/,
// docs/lcm.md "Physical bounds").
struct SafetyConfig {
  double workspace_margin_m = 0.05;          // beyond an arm's reach (URDF triangle bound)
  double joint_position_tolerance_rad = 0.1; // beyond the URDF position limits
  double joint_velocity_factor = 2.0;        // x the URDF velocity limit
  double joint_effort_factor = 1.5;          // x the URDF effort limit
  double hand_force_max_N = 200.0;           // |f| of a received hand wrench
  double hand_torque_max_N_m = 20.0;         // |t| of a received hand wrench
  double joint_limit_margin_rad = 0.02;      // suture master: a joint this close to a limit is at it
  CollisionConfig collision;                 // the collision monitor (core/safety/collision_monitor.h)
};

struct RealtimeConfig {
  bool enabled = false;       // SCHED_FIFO etc. only when true
  int priority = 80;          // SCHED_FIFO priority, 1..99
  int cpu = -1;               // CPU to pin the loop thread to; -1 = no affinity
  bool lock_memory = true;    // mlockall() before the loop starts
};

struct LoopConfig {
  double rate_hz = 1000.0;
  int max_consecutive_overruns = 10;
  RealtimeConfig realtime;
};

struct ArmConfig {
  bool present = true;
  char urdf[kConfigPathLength] = {};        // resolved: relative paths joined to the file's directory
  char tip_frame[kConfigNameLength] = {};   // "handle" (MTM) or "tool_tip" (PSM) by default
  double base_position_m[3] = {0.0, 0.0, 0.0};  // arm base origin in the world frame
  double base_rpy_rad[3] = {0.0, 0.0, 0.0};     // URDF roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)
};

struct WorldConfig {
  double gravity_mps2[3] = {0.0, 0.0, -9.81};
};

struct SimConfig {
  int seed = 1;
  int substeps = 1;           // integration steps per control period
  bool realtime = false;      // pace the simulated clock to the wall clock
  bool world = true;          // simulate the tissue phantom, the needle and the trocar sensor
  double marks_separation_m = 0.012;  // the phantom's two marks, this far apart
  // The needle in the holder's jaw (sim_hal/grasp_slip.h): rigid unless grasp_slip.
  bool grasp_slip = false;
  double grasp_grip_force_n = 10.0;
  double grasp_friction_coefficient = 0.3;
  // The simulated arms' true joint friction: the URDF's nominal moved by these fractions per
  // joint (sim_hal/arm_sim.h). The controller never reads them.
  double friction_coulomb_deviation[kArmCount][8] = {};
  double friction_viscous_deviation[kArmCount][8] = {};
};

// The control paradigms of Sec. III-B, in the order of core/assist/paradigm.h's ParadigmKind.
enum class ParadigmChoice : int32_t { kTelemanipulation = 0, kSupervised = 1, kSharedVf = 2, kSharedMapping = 3 };

struct AssistConfig {
  ParadigmChoice insertion_paradigm = ParadigmChoice::kSharedMapping;
  ParadigmChoice extraction_paradigm = ParadigmChoice::kSharedMapping;
  char selection_password[8] = "RL";   // right (R) and left (L) gripper closures
  char insertion_password[8] = "RR";
  char extraction_password[8] = "LL";
  double password_timeout_s = 2.0;
  double touch_threshold_N = 0.5;      // rho_s
  double touch_tissue_stiffness_N_per_m = 0.0;  // indentation correction of the touch; 0: none
  double needle_radius_m = 0.00875;    // GL-222: 17.5 mm external diameter
  double needle_grasp_angle_rad = 2.4; // where PSM1 holds the needle, along the arc from the tip
  double insertion_angle_rad = 0.15;   // beta_i
  double extraction_angle_rad = 0.4;   // beta_e
  double needle_arc_rad = 3.14159265358979;
  double extraction_tail_margin_rad = 0.08;
  double extraction_grasp_sweep_rad = 0.0;  // arc one PSM2 grasp draws before a regrasp; 0: no regrasp
  double insertion_grasp_sweep_rad = 0.0;   // arc of the insertion path one PSM1 grasp drives; 0: no regrasp
  double scale = 0.2;                  // s, master-to-slave motion scale
  double insertion_stiffness_N_per_m = 300.0;   // k_d
  double extraction_stiffness_N_per_m = 150.0;
  double stiffness_filter_gain_per_s = 2.0;     // K_p
  double adaptation_threshold_N = 2.0;          // rho_m
  double observer_gain_per_s = 50.0;            // K_I
  double supervised_velocity_per_s = 0.2;       // trapezoidal law, sigma units
  double supervised_acceleration_per_s2 = 0.4;
  // The controller's friction model (core/model/joint_friction.h): the URDF's <dynamics> with
  // these widths, or the identified file (`suture identify friction`) when one is given.
  double friction_width_revolute_rad_per_s = 0.01;
  double friction_width_prismatic_m_per_s = 0.001;
  char friction_file[kConfigPathLength] = {};  // "" = the URDF nominal
};

// The simulated user study's own settings (`suture study`, docs/results.md).
struct StudyConfig {
  int subjects = 30;                   // --subjects overrides it
  double success_tolerance_m = 0.002;  // entry and exit within this of their marks
  double phase_timeout_s = 30.0;       // a phase not completed in this long ends there
  // Scales of the virtual surgeon's error spreads (sim::SubjectSpreads; 1 = the distributions
  // of docs/results.md, 0 = none).
  double spread_grasp_offset = 1.0;
  double spread_touch = 1.0;
  double spread_start = 1.0;
  double spread_tremor = 1.0;
  double spread_judgement = 1.0;
};

struct Config {
  char source_file[kConfigPathLength] = {};  // the file label it was read from
  HalConfig hal;
  LoopConfig loop;
  ArmConfig arms[kArmCount] = {              // indexed by ArmId
      {true, {}, "handle"}, {true, {}, "handle"}, {true, {}, "tool_tip"}, {true, {}, "tool_tip"}};
  WorldConfig world;
  SimConfig sim;
  AssistConfig assist;
  SafetyConfig safety;
  StudyConfig study;

  ArmConfig& arm(ArmId id) { return arms[static_cast<int>(id)]; }
  const ArmConfig& arm(ArmId id) const { return arms[static_cast<int>(id)]; }
};

// ---------------------------------------------------------------------------------------------
// The core's rows (config_keys.cpp), their paths from the root of the file.
ConfigRows<Config> core_config_rows();

// Reads a configuration file into *out (app/config_file.h's load_config): what a command outside
// app/ (the emulators in sim_hal/) is handed, since only app/ does file I/O for the configuration.
using ConfigFileLoader = bool (*)(const char* path, Config* out, ConfigErrors* errors);

}  // namespace suture
