// The rows of /hal/socketcan (socketcan_config.h).
#include "hal/socketcan/socketcan_config.h"

#include "core/config/config_key_rows.h"

namespace suture {
namespace {

using namespace config_rows;
#define BIND(T, member) BIND_IN(SocketCanConfig, T, member)

const char* const kCanSlaveModeNames[] = {"position", "velocity", nullptr};
const char* const kCanClockNames[] = {"monotonic", "sync", nullptr};
const char* const kCanFrameFormatNames[] = {"classic", "fd", nullptr};

#define CAN_ARM_ROWS(I, NAME)                                          \
  string_key("/arms/" NAME "/interface", BIND(char[kCanInterfaceLength], arms[I].interface), "CAN interface (bus) of the arm's drives."),                                          \
      int_key("/arms/" NAME "/first_node", BIND(int, arms[I].first_node), 1, 127, \
              "", "CANopen node id of axis 0; axis i is first_node + i."),                                \
      array_key("/arms/" NAME "/counts_per_unit", BIND(double[8], arms[I].counts_per_unit), 1, 1e9, "1/rad, 1/m", "Encoder counts per rad (revolute) or m (prismatic), per axis."), \
      array_key("/arms/" NAME "/velocity_lsb", BIND(double[8], arms[I].velocity_lsb), 1e-9, 1, "rad/s, m/s", "Velocity per bit of the feedback's 16-bit velocity, per axis."), \
      array_key("/arms/" NAME "/torque_per_amp", BIND(double[8], arms[I].torque_per_amp), 1e-6, 1000, "N m/A, N/A", "Joint effort per motor ampere (torque constant through the coupling)."), \
      number_key("/arms/" NAME "/current_lsb_A", BIND(double, arms[I].current_lsb_A), 1e-7, 1, "A", "Current per bit of the 16-bit current (feedback and torque target).")

const ConfigKey kKeys[] = {
    int_key("/bitrate_bps", BIND(int, bitrate_bps), 10000, 1000000, "bit/s",
            "Bit rate of every CAN bus (CAN FD: the nominal rate of the arbitration phase); the bus-load check plans against it."),
    enum_key("/frame_format", BIND(CanFrameFormat, frame_format), kCanFrameFormatNames,
             "Cyclic frames: classic CAN (an 8-byte PDO per axis) or CAN FD (a packed frame per arm; every bus needs MTU 72)."),
    int_key("/fd/data_bitrate_bps", BIND(int, fd_data_bitrate_bps), 10000,
            8000000, "bit/s", "CAN FD: bit rate of the data phase (bit-rate switching); at least /hal/socketcan/bitrate_bps."),
    bool_key("/fd/bit_rate_switch", BIND(bool, fd_bit_rate_switch),
             "CAN FD: send the cyclic frames with BRS (data phase at data_bitrate_bps); false: all at the nominal rate."),
    enum_key("/slave_mode", BIND(CanSlaveMode, slave_mode), kCanSlaveModeNames,
             "PSM drives' mode: cyclic synchronous position or velocity (masters: torque)."),
    int_key("/heartbeat_period_ms", BIND(int, heartbeat_period_ms), 10, 10000,
            "ms", "Heartbeat producer time written to every node (object 0x1017) at start-up."),
    int_key("/heartbeat_timeout_ms", BIND(int, heartbeat_timeout_ms), 20, 60000,
            "ms", "A node whose heartbeat is older than this is a fault (heartbeat consumer)."),
    int_key("/pdo_timeout_periods", BIND(int, pdo_timeout_periods), 1, 100,
            "periods", "Consecutive periods without an axis' feedback PDO that make a fault (fewer: stale)."),
    number_key("/read_deadline_fraction", BIND(double, read_deadline_fraction),
               0.05, 0.9, "", "How long read() waits for the feedback PDOs after SYNC, as a fraction of the period."),
    int_key("/startup_timeout_ms", BIND(int, startup_timeout_ms), 10, 60000,
            "ms", "Start-up: how long to wait for boot-up, SDO answers and drive state changes."),
    enum_key("/clock", BIND(CanClockSource, clock), kCanClockNames,
             "Loop clock: the wall clock (real time) or the SYNC count (lockstep with the drives, for emulators)."),
    int_key("/sync_read_timeout_ms", BIND(int, sync_read_timeout_ms), 1, 60000,
            "ms", "With the sync clock: how long read() waits for the feedback PDOs (wall time)."),
    CAN_ARM_ROWS(0, "MTMR"),
    CAN_ARM_ROWS(1, "MTML"),
    CAN_ARM_ROWS(2, "PSM1"),
    CAN_ARM_ROWS(3, "PSM2"),
    string_key("/io/interface", BIND(char[kCanInterfaceLength], io_interface),
               "CAN interface of the console IO node (pedals, head sensor)."),
    int_key("/io/node", BIND(int, io_node), 1, 127, "",
            "CANopen node id of the console IO node."),
    int_key("/trocar/PSM1/node", BIND(int, trocar_node[0]), 1, 127, "",
            "Node id of PSM1's trocar force sensor (on PSM1's bus)."),
    int_key("/trocar/PSM2/node", BIND(int, trocar_node[1]), 1, 127, "",
            "Node id of PSM2's trocar force sensor (on PSM2's bus)."),
    number_key("/trocar/force_lsb_N", BIND(double, trocar_force_lsb_N), 1e-6, 1,
               "N", "Force per bit of the trocar sensors' 16-bit readings."),
};

#undef CAN_ARM_ROWS
#undef BIND

}  // namespace

ConfigRows<SocketCanConfig> socketcan_config_rows() {
  return ConfigRows<SocketCanConfig>{kKeys, static_cast<int>(sizeof kKeys / sizeof kKeys[0])};
}

}  // namespace suture
