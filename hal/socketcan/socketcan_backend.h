// The SocketCAN HAL backend "socketcan": CiA 402 servo drives (one CANopen node per axis), the
// console IO node and the trocar force sensors on one or more CAN buses, classic or CAN FD
// (/hal/socketcan/frame_format). The frame map is hal/socketcan/canopen.h, its FD part
// hal/socketcan/canfd_frames.h (and docs/can.md, config/can/suture.dbc, suture_fd.dbc).
//
// Start-up (open): per bus, NMT reset communication and a boot-up from every expected node;
// expedited SDOs to each node (device type read back and checked; heartbeat producer time;
// drives: mode of operation CST for masters, CSP or CSV for slaves, communication cycle period,
// synchronous window); NMT start and an operational heartbeat from each node; every drive
// brought to "switched on". The bus-load check runs before any socket is opened.
//
// Each period:
//   read()  drains what arrived since the last period (asynchronous frames: statusword,
//           heartbeat, EMCY; a feedback PDO here came after its deadline and is a protocol
//           error), sends SYNC on every bus, then waits for the feedback PDOs of every node
//           until all are in or read_deadline_fraction of the period has passed.
//   write() one batch per bus (sendmmsg): controlwords that change (enable operation, halt,
//           shutdown) and the cyclic targets, which the drives apply at the next SYNC.
// The drives sample at SYNC and apply the targets received before it: the controller's
// command of tick k acts from SYNC k + 1 on, as on the simulated HAL.
//
// Faults, each named in faults().last_message with the arm, axis, node and bus: a missed
// heartbeat, an axis' feedback missing for pdo_timeout_periods, an EMCY, a drive leaving
// operation enabled or a node leaving operational, bus-off or error-passive, a malformed or
// unexpected frame (counted in protocol_errors, never applied). Any of them latches: from the
// same tick on, read() returns -1 (the loop writes its safe state) and write() sends shutdown to
// every drive whatever it is given, so the amplifiers are off from the next SYNC, within one
// period. The latch holds until close.
//
// Clock (/hal/socketcan/clock): "monotonic" runs the loop on CLOCK_MONOTONIC with read()'s
// deadline inside the period (a controller box); "sync" makes the SYNC count the time (one
// period per SYNC, sleep_until returns at once, read() waits up to sync_read_timeout_ms), so
// the loop runs in lockstep with the drives as fast as they answer (the emulated drives under
// QEMU's software CPU, where 200 Hz real time is out of reach). The heartbeat consumer always
// uses wall time: the nodes produce heartbeats on their own timers.
//
// read, write, now_ns, sleep_until and faults make no allocation.
//
// Files: can_backend_config.cpp (configuration translation), can_bus_plan.cpp (node table and
// bus-load plan), can_backend_state.h (the backend's state), can_backend_startup.cpp (NMT/SDO
// start-up), socketcan_backend.cpp (the cyclic exchange), socketcan_hal_methods.cpp (the
// hal_methods table).
#pragma once

#include <cstdint>
#include <string>

#include "hal/socketcan/socketcan_config.h"
#include "hal/socketcan/socketcan_config.h"
#include "hal/hal.h"
#include "hal/socketcan/canopen.h"

namespace suture::can {

constexpr int kMaxBuses = 4;
constexpr double kMaxBusLoad = 0.70;  // the share of a bus a configuration may plan for

struct CanArmSetup {
  bool present = false;
  int bus = 0;                  // index into CanBackendConfig::bus_interface
  int first_node = 1;
  int axis_count = 0;           // MTM 8 (gripper sensed, not driven), PSM 7
  double counts_per_unit[HAL_MAX_AXES] = {};
  double velocity_lsb[HAL_MAX_AXES] = {};
  double torque_per_amp[HAL_MAX_AXES] = {};
  double current_lsb_A = 1e-4;
  double effort_limit[HAL_MAX_AXES] = {};    // URDF, for the range checks
  double velocity_limit[HAL_MAX_AXES] = {};
  double position_limit[HAL_MAX_AXES] = {};  // largest |limit|
};

// The backend's own configuration (plain data), filled from suture::Config by
// can_backend_config_from and passed to hal_methods.open.
struct CanBackendConfig {
  int bus_count = 0;
  char bus_interface[kMaxBuses][kCanInterfaceLength] = {};
  CanArmSetup arms[HAL_ARM_COUNT];
  int io_bus = 0;
  int io_node = 41;
  int trocar_node[2] = {42, 43};   // on the bus of PSM1, PSM2
  double trocar_force_lsb_N = 0.001;
  int bitrate_bps = 1000000;       // classic; CAN FD: the nominal rate
  CanFrameFormat frame_format = CanFrameFormat::kClassic;
  int fd_data_bitrate_bps = 5000000;
  bool fd_bit_rate_switch = true;
  double rate_hz = 200.0;
  CanSlaveMode slave_mode = CanSlaveMode::kPosition;
  int heartbeat_period_ms = 100;
  int heartbeat_timeout_ms = 350;
  int pdo_timeout_periods = 3;
  double read_deadline_fraction = 0.5;
  int64_t read_wait_ns = 0;        // > 0: wait this long instead (tests on a loaded host)
  CanClockSource clock = CanClockSource::kMonotonic;
  int sync_read_timeout_ms = 1000; // sync clock: read()'s wait, wall time
  int startup_timeout_ms = 2000;
  char source_file[kConfigPathLength] = {};  // for messages
};

// What a node is to the backend and the emulator.
enum class NodeKind : uint8_t { kNone, kAxis, kIo, kTrocar };
struct NodeRef {
  NodeKind kind = NodeKind::kNone;
  int arm = -1;   // kAxis: hal_arm; kTrocar: 0 (PSM1) or 1 (PSM2)
  int axis = -1;
};
// The node table of one bus: nodes[bus][node].
struct NodeTable {
  NodeRef nodes[kMaxBuses][kMaxNode + 1];
};

// The arms' buses, nodes, scaling and limits from a configuration (the URDFs are read for the
// limits). false with *error naming the key or node on a bad or clashing configuration.
bool can_backend_config_from(const Config& config, const SocketCanConfig& socketcan, CanBackendConfig* out,
                             std::string* error);
// Checks node ids (range, duplicates per bus) and the 16-bit ranges; fills *table.
bool build_node_table(const CanBackendConfig& config, NodeTable* table, std::string* error);
// True for an axis that takes a cyclic target (every axis but the MTM gripper).
bool axis_is_driven(int arm, int axis);

// The planned traffic of one bus per period, worst-case stuffing. Bits are nominal bit times:
// a CAN FD frame's data phase at data_bitrate_bps counts as its duration times the nominal rate.
struct BusLoad {
  int frames_per_period = 0;
  double bits_per_period = 0.0;   // cyclic frames, plus heartbeats averaged over the period
  double load = 0.0;              // bits per second / bit rate
  double cyclic_bits = 0.0;       // the frames of every period
  double event_bits_per_s = 0.0;  // heartbeats
  double max_rate_hz = 0.0;       // the rate at which the load would be kMaxBusLoad
};
void compute_bus_loads(const CanBackendConfig& config, BusLoad out[kMaxBuses]);
// One frame's worst-case duration in nominal bit times: classic (worst_case_frame_bits) or CAN FD
// (worst_case_fd_frame_bits, the data phase scaled by nominal / data rate with BRS).
double frame_nominal_bits(const CanBackendConfig& config, int length, bool fd);
// false with the message "bus vcan0: planned load 77.4 % (...) is over 70 %..." for the first
// bus over kMaxBusLoad.
bool check_bus_loads(const CanBackendConfig& config, std::string* error);

// The clock the backend runs on: CLOCK_MONOTONIC by default, the SYNC count (period per SYNC
// sent, sleep_until returns at once) with CanClockSource::kSync; tests give their own.
struct CanClock {
  void* context = nullptr;
  int64_t (*now_ns)(void* context) = nullptr;
  void (*sleep_until)(void* context, int64_t deadline_ns) = nullptr;
};

class CanBackend;
// Opens the backend on descriptors the caller owns (one per bus, in bus order; a socketpair end
// in the tests), with `clock` (null: CLOCK_MONOTONIC). Runs the whole start-up. nullptr with
// *error filled on a refused configuration or a failed start-up.
CanBackend* can_backend_create(const CanBackendConfig& config, const int* bus_fds, const CanClock* clock,
                               hal_error* error);
// Opens a CAN_RAW socket per bus and then as above; the backend owns and closes them.
CanBackend* can_backend_open(const CanBackendConfig& config, hal_error* error);
void can_backend_destroy(CanBackend* backend);

int can_backend_read(CanBackend* b, hal_input_frame* in);
int can_backend_write(CanBackend* b, const hal_output_frame* out);
int64_t can_backend_now_ns(CanBackend* b);
void can_backend_sleep_until(CanBackend* b, int64_t deadline_ns);
void can_backend_faults(CanBackend* b, hal_fault_report* report);
// The present arms; a master takes EFFORT, a PSM its drives' cyclic mode (/hal/socketcan/
// slave_mode), each HOLD and DISABLED too; the one period SYNC is produced at.
void can_backend_capabilities(const CanBackend* b, hal_capabilities* caps);

// For tests and tools.
struct CanBackendStats {
  uint64_t frames_sent = 0;
  uint64_t frames_received = 0;
  uint64_t send_calls = 0;        // system calls that sent frames
  uint64_t syncs = 0;
  uint64_t late_pdos = 0;
  uint64_t stale_axes = 0;        // axis-periods without fresh feedback
};
const CanBackendStats& can_backend_stats(const CanBackend* b);
DriveState can_backend_drive_state(const CanBackend* b, int arm, int axis);

CanBackend* can_backend(hal_backend* backend);
hal_backend* as_hal_backend(CanBackend* backend);

}  // namespace suture::can

// The backend's method table, name "socketcan"; open() takes a const suture::can::CanBackendConfig*.
extern "C" const hal_methods socketcan_hal_methods;
