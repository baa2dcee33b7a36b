// The rows of /hal/fpga (fpga_config.h).
#include "hal/fpga/fpga_config.h"

#include "core/config/config_key_rows.h"

namespace suture {
namespace {

using namespace config_rows;
#define BIND(T, member) BIND_IN(FpgaConfig, T, member)

const char* const kFpgaClockNames[] = {"host", "board", nullptr};

// One arm's FPGA rows: its boards, conversions, coupling and the backend's joint servo.
#define FPGA_ARM_ROWS(I, NAME)           \
  array_key("/arms/" NAME "/boards", BIND(double[2], arms[I].boards), 0, 15, "",       \
            "Board numbers carrying axes 0-3 and 4-7 (integers; each board one arm's)."),                        \
      array_key("/arms/" NAME "/encoder_counts_per_unit",                                               \
                BIND(double[8], arms[I].encoder_counts_per_unit), 1, 1e9, "counts/rad or m",   \
                "Encoder counts per actuator radian (metre for a prismatic actuator)."),                        \
      array_key("/arms/" NAME "/pot_counts_per_unit", BIND(double[8], arms[I].pot_counts_per_unit), 1, 1e9, "counts/rad or m", "Potentiometer ADC counts per actuator radian (or metre)."),   \
      array_key("/arms/" NAME "/pot_offset_counts", BIND(double[8], arms[I].pot_offset_counts), 0, 65535, "counts", "Potentiometer ADC reading at actuator position 0."),           \
      array_key("/arms/" NAME "/dac_counts_per_A", BIND(double[8], arms[I].dac_counts_per_A), 1, 1e6, "counts/A",  \
                "Current command (DAC) and feedback (ADC) counts per ampere about the 0x8000 midpoint."),       \
      array_key("/arms/" NAME "/torque_constant", BIND(double[8], arms[I].torque_constant), \
                0, 1000, "N m/A or N/A", "Actuator torque (force) per motor ampere, gear included."),          \
      array_key("/arms/" NAME "/current_limit_A", BIND(double[8], arms[I].current_limit_A),    0, 6.25, "A",                                                        \
                "Command clamp and feedback limit per axis; 0 = no motor (never enabled)."),                   \
      int_key("/arms/" NAME "/coupling_axis", BIND(int, arms[I].coupling_axis), 0, \
              4, "", "First axis of the 4x4 actuator-to-joint coupling block (identity elsewhere)."),           \
      array_key("/arms/" NAME "/coupling", BIND(double[16], arms[I].coupling), -100,  \
                100, "", "Actuator-to-joint position coupling block, row-major: q_joint = C q_actuator."),      \
      array_key("/arms/" NAME "/servo_kp", BIND(double[8], arms[I].servo_kp), 0, 1e5,      \
                "N m/rad or N/m", "Proportional gain of the backend's joint servo (HOLD, POSITION, VELOCITY)."), \
      array_key("/arms/" NAME "/servo_kd", BIND(double[8], arms[I].servo_kd), 0, 1e4,      \
                "N m s/rad or N s/m", "Derivative gain of the backend's joint servo."),                         \
      bool_key("/arms/" NAME "/servo_gravity", BIND(bool, arms[I].servo_gravity), \
               "The joint servo adds the gravity torques of the arm's model.")

const ConfigKey kKeys[] = {
    string_key("/device", BIND(char[kConfigPathLength], device),
               "Register window to mmap: a UIO device (/dev/uioN), a file, or a shared-memory object."),
    enum_key("/clock", BIND(FpgaClock, clock), kFpgaClockNames,
             "The loop's clock: the host's CLOCK_MONOTONIC, or the boards' timestamp (an emulator's time)."),
    int_key("/firmware_minor", BIND(int, firmware_minor), 0, 65535, "",
            "Lowest firmware minor version accepted (the major version is the register map's)."),
    number_key("/watchdog_ms", BIND(double, watchdog_ms), 1, 1000, "ms",
               "Board watchdog: amplifiers off when no command is posted for this long."),
    number_key("/board_clock_timeout_ms", BIND(double, board_clock_timeout_ms), 1, 10000,
               "ms", "With the board clock: wall time a wait may last before the boards count as stopped."),
    int_key("/stale_reads", BIND(int, stale_reads), 0, 100, "reads",
            "Consecutive reads of an unchanged board timestamp tolerated (flagged stale) before a read fails."),
    number_key("/pot_tolerance_rad", BIND(double, pot_tolerance_rad), 0.001, 1,
               "rad", "Encoder-potentiometer disagreement allowed on a revolute actuator (and the largest encoder jump)."),
    number_key("/pot_tolerance_m", BIND(double, pot_tolerance_m), 0.0001, 0.1, "m",
               "The same on a prismatic actuator."),
    number_key("/pot_latency_ms", BIND(double, pot_latency_ms), 0, 1000, "ms",
               "How long a disagreement may last before it is an encoder fault."),
    int_key("/current_violations", BIND(int, current_violations), 1, 100000, "reads",
            "Consecutive reads with a current feedback beyond its limit that power the arm off."),
    int_key("/console_board", BIND(int, console_board), 0, 15, "",
            "Board whose digital inputs carry the console pedals and the head sensor."),
    FPGA_ARM_ROWS(0, "MTMR"),
    FPGA_ARM_ROWS(1, "MTML"),
    FPGA_ARM_ROWS(2, "PSM1"),
    FPGA_ARM_ROWS(3, "PSM2"),
    bool_key("/emulator/lockstep", BIND(bool, emulator.lockstep),
             "Emulator: advance one control period per complete command post instead of running free."),
    number_key("/emulator/update_hz", BIND(double, emulator.update_hz), 100, 100000, "Hz",
               "Emulator, running free: how often the boards refresh their registers."),
};

#undef FPGA_ARM_ROWS
#undef BIND

}  // namespace

ConfigRows<FpgaConfig> fpga_config_rows() {
  return ConfigRows<FpgaConfig>{kKeys, static_cast<int>(sizeof kKeys / sizeof kKeys[0])};
}

}  // namespace suture
