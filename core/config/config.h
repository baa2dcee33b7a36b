// The configuration of one run: a JSON file read once at start-up into a plain struct.
//
// One table of key descriptors (config.cpp, kKeys) is the only place a key is defined: its
// JSON-pointer path, type, default or requirement, range, unit and a one-line doc. The parser
// validates a file against that table and fills suture::Config; print_config_keys_markdown()
// prints the same table for docs/configuration.md (a unit test keeps the two equal).
//
// Config is plain data (fixed-size char arrays, no pointers, no heap), so it can be copied into
// the real-time side as it is. Parsing allocates and may read a file: start-up only.
//
// Errors are one line each, every one of them reported, never just the first:
//   run.json: /loop/rate_hz: 20 is out of range: expected a number in [50, 5000] Hz
//   run.json: /arms/PSM3: unknown key (expected one of: MTMR, MTML, PSM1, PSM2)
//   run.json: /arms/PSM1/urdf: required key is missing (expected a path string of 1 to 255
//             bytes; required when /arms/PSM1/present is true)
//   run.json:7:15: JSON syntax error: syntax error while parsing object key - ...
// Duplicate keys are errors too. A syntax error stops the parse, so it is reported alone.
//
// Adding a key: add a field below (with the same default as the table) and one row to kKeys
// in config.cpp, then regenerate docs/configuration.md (see that file). A new section such as
// /assist/... is just rows whose paths start with /assist/ and a nested struct here.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

namespace suture {

constexpr int kConfigPathLength = 256;   // file paths, NUL included
constexpr int kConfigNameLength = 64;    // frame names and other short strings, NUL included
constexpr int kConfigMaxArrayLength = 16;

// ---------------------------------------------------------------------------------------------
// The arms. Index into Config::arms with these; the order is fixed.
enum class ArmId : int32_t { kMTMR = 0, kMTML = 1, kPSM1 = 2, kPSM2 = 3 };
constexpr int kArmCount = 4;
// "MTMR", "MTML", "PSM1", "PSM2"; "?" out of range.
const char* arm_name(int arm);
inline bool arm_is_master(int arm) { return arm == 0 || arm == 1; }

// ---------------------------------------------------------------------------------------------
// The struct. Defaults here equal the table's (a test checks it); enum fields are 32-bit.
enum class HalBackend : int32_t { kSim = 0, kSocketCan = 1, kFpga = 2 };
// "sim", "socketcan", "fpga": the spellings used in the file.
const char* hal_backend_name(HalBackend backend);

// /hal/socketcan/...: the CAN drives (hal/socketcan/socketcan_backend.h turns it into the
// backend's own configuration). Per-axis arrays hold HAL_MAX_AXES entries; a PSM uses 7.
enum class CanSlaveMode : int32_t { kPosition = 0, kVelocity = 1 };  // CSP or CSV for the PSMs
// The backend's clock: the wall clock (CLOCK_MONOTONIC, real time), or the drives' SYNC count
// (lockstep: one period per SYNC, as fast as the drives answer; for emulation on slow CPUs).
enum class CanClockSource : int32_t { kMonotonic = 0, kSync = 1 };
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
  int bitrate_bps = 1000000;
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
  SocketCanConfig socketcan;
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
  double needle_radius_m = 0.00875;    // GL-222: 17.5 mm external diameter
  double needle_grasp_angle_rad = 2.4; // where PSM1 holds the needle, along the arc from the tip
  double insertion_angle_rad = 0.15;   // beta_i
  double extraction_angle_rad = 0.4;   // beta_e
  double extraction_sweep_rad = 2.0;
  double scale = 0.2;                  // s, master-to-slave motion scale
  double insertion_stiffness_N_per_m = 300.0;   // k_d
  double extraction_stiffness_N_per_m = 150.0;
  double stiffness_filter_gain_per_s = 2.0;     // K_p
  double adaptation_threshold_N = 2.0;          // rho_m
  double observer_gain_per_s = 50.0;            // K_I
  double supervised_velocity_per_s = 0.2;       // trapezoidal law, sigma units
  double supervised_acceleration_per_s2 = 0.4;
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

  ArmConfig& arm(ArmId id) { return arms[static_cast<int>(id)]; }
  const ArmConfig& arm(ArmId id) const { return arms[static_cast<int>(id)]; }
};

// ---------------------------------------------------------------------------------------------
// Errors: start-up only, allocation is fine. Messages are appended, one line each (no '\n').
struct ConfigErrors {
  std::vector<std::string> messages;

  bool empty() const { return messages.empty(); }
  size_t size() const { return messages.size(); }
  void add(std::string message) { messages.push_back(std::move(message)); }
  // Every message on its own line.
  void print(FILE* stream) const;
};

// Reads and validates the file at `path`. Relative paths inside it resolve against the
// directory of `path` (made absolute with the current directory if `path` is relative).
// Returns true and fills *out on success. On failure returns false, leaves *out untouched and
// appends every error to *errors. `out` and `errors` may be null (validate only / discard).
// Never throws.
bool load_config(const char* path, Config* out, ConfigErrors* errors);

// The same on text in memory. `file_label` names the source in messages; `base_dir` is
// the directory relative paths resolve against (null or "" leaves them as written).
bool parse_config_text(const char* text, const char* file_label, const char* base_dir, Config* out,
                       ConfigErrors* errors);

// The key table as the Markdown table in docs/configuration.md, followed by a newline.
std::string config_keys_markdown();
void print_config_keys_markdown(FILE* stream);

// ---------------------------------------------------------------------------------------------
// The table itself, for tools and tests. Not needed to read a configuration.
enum class ConfigType : uint8_t {
  kBool,
  kInteger,      // a JSON integer (no fraction, no exponent); the field is an int
  kNumber,       // any JSON number; the field is a double
  kString,       // the field is a char array
  kPath,         // a string naming a file; relative ones resolve against the config's directory
  kEnum,         // a string among enum_values; the field is a 32-bit enum, index = value
  kNumberArray,  // exactly array_length numbers; the field is double[array_length]
};

struct ConfigKey {
  const char* path;            // JSON pointer, e.g. "/arms/PSM1/urdf"
  ConfigType type;
  const char* default_json;    // the default as JSON text; null = no default (see required_*)
  bool required;               // must be present in the file
  const char* required_if;     // or: must be present when this bool key is true
  double min;                  // inclusive; NaN = unbounded. Strings: length in bytes.
  double max;                  //   Arrays: each element.
  int array_length;            // kNumberArray only
  const char* const* enum_values;  // kEnum only; null-terminated
  const char* unit;            // "" = none
  const char* doc;             // one line
  void* (*field)(Config&);     // where the value goes
  int capacity;                // kString/kPath: size of the char array, NUL included
};

// The table, in the order of the documentation.
const ConfigKey* config_keys(int* count);

}  // namespace suture
