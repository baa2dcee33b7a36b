// The socketcan backend's configuration, /hal/socketcan/... of the run's file: bit rates and frame
// format, timeouts, each arm's bus, nodes and scaling, the console IO and trocar nodes
// (docs/can.md). can_backend_config_from (socketcan_backend.h) turns it and the core's Config
// into the backend's own CanBackendConfig.
#pragma once

#include <cstdint>

#include "core/config/config.h"

namespace suture {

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

// The section's rows (paths below its prefix; app/backends.cpp binds them in the backend's row).
ConfigRows<SocketCanConfig> socketcan_config_rows();

}  // namespace suture
