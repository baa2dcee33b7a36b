// The key table: the one place a configuration key is defined (path, type, default, range,
// unit, doc and the Config field it fills). The parser (config_parser.cpp) and the Markdown
// generator (config_markdown.cpp) read it through config_keys().
#include "core/config/config.h"
#include "core/config/config_key_rows.h"

#include <cstdio>
#include <string>

namespace suture {

namespace {

using namespace config_rows;
#define BIND(T, member) BIND_IN(Config, T, member)

const char* const kHalBackendNames[] = {"sim", "socketcan", "fpga", nullptr};
const char* const kCanSlaveModeNames[] = {"position", "velocity", nullptr};
const char* const kCanClockNames[] = {"monotonic", "sync", nullptr};
const char* const kCanFrameFormatNames[] = {"classic", "fd", nullptr};
const char* const kParadigmNames[] = {"telemanipulation", "supervised", "shared_vf", "shared_mapping", nullptr};
const char* const kFpgaClockNames[] = {"host", "board", nullptr};

// THE TABLE: the one place keys are defined. Keep the defaults equal to those in config.h.
#define ARM_ROWS(I, NAME, TIP)                                                                    \
  bool_key("/arms/" NAME "/present", BIND(bool, arms[I].present), "true",                         \
           "Whether the arm takes part in this run; an absent arm needs no other key."),          \
      required_if(path_key("/arms/" NAME "/urdf", BIND(char[kConfigPathLength], arms[I].urdf),    \
                           nullptr, "URDF model of the arm (relative: to the config file)."),     \
                  "/arms/" NAME "/present"),                                                      \
      string_key("/arms/" NAME "/tip_frame", BIND(char[kConfigNameLength], arms[I].tip_frame),    \
                 "\"" TIP "\"", "URDF link whose pose is the arm's controlled tip."),             \
      array_key("/arms/" NAME "/base_position_m", BIND(double[3], arms[I].base_position_m),       \
                "[0, 0, 0]", -100, 100, "m", "Origin of the arm base (URDF root) in the world."), \
      array_key("/arms/" NAME "/base_rpy_rad", BIND(double[3], arms[I].base_rpy_rad), "[0, 0, 0]", \
                -7, 7, "rad",                                                                     \
                "Base orientation in the world, URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll).")


// One arm's simulated friction deviation (issue 13: the simulated robot differs from its URDF).
#define SIM_FRICTION_ROWS(I, NAME)                                                                        \
  array_key("/sim/friction/" NAME "/coulomb_deviation", BIND(double[8], sim.friction_coulomb_deviation[I]), \
            "[0, 0, 0, 0, 0, 0, 0, 0]", -0.9, 10, "",                                                    \
            "Simulated arm's true Coulomb friction per joint = URDF friction x (1 + this)."),           \
      array_key("/sim/friction/" NAME "/viscous_deviation", BIND(double[8], sim.friction_viscous_deviation[I]), \
                "[0, 0, 0, 0, 0, 0, 0, 0]", -0.9, 10, "",                                                \
                "Simulated arm's true viscous friction per joint = URDF damping x (1 + this).")

// One arm's FPGA rows: its boards, conversions, coupling and the backend's joint servo.
#define FPGA_ARM_ROWS(I, NAME, BOARDS, ENCODER, POT, POT_OFFSET, KT, COUPLING_AXIS, COUPLING, KP, KD)           \
  array_key("/hal/fpga/arms/" NAME "/boards", BIND(double[2], hal.fpga.arms[I].boards), BOARDS, 0, 15, "",       \
            "Board numbers carrying axes 0-3 and 4-7 (integers; each board one arm's)."),                        \
      array_key("/hal/fpga/arms/" NAME "/encoder_counts_per_unit",                                               \
                BIND(double[8], hal.fpga.arms[I].encoder_counts_per_unit), ENCODER, 1, 1e9, "counts/rad or m",   \
                "Encoder counts per actuator radian (metre for a prismatic actuator)."),                        \
      array_key("/hal/fpga/arms/" NAME "/pot_counts_per_unit", BIND(double[8], hal.fpga.arms[I].pot_counts_per_unit), \
                POT, 1, 1e9, "counts/rad or m", "Potentiometer ADC counts per actuator radian (or metre)."),   \
      array_key("/hal/fpga/arms/" NAME "/pot_offset_counts", BIND(double[8], hal.fpga.arms[I].pot_offset_counts), \
                POT_OFFSET, 0, 65535, "counts", "Potentiometer ADC reading at actuator position 0."),           \
      array_key("/hal/fpga/arms/" NAME "/dac_counts_per_A", BIND(double[8], hal.fpga.arms[I].dac_counts_per_A), \
                "[5242.88, 5242.88, 5242.88, 5242.88, 5242.88, 5242.88, 5242.88, 5242.88]", 1, 1e6, "counts/A",  \
                "Current command (DAC) and feedback (ADC) counts per ampere about the 0x8000 midpoint."),       \
      array_key("/hal/fpga/arms/" NAME "/torque_constant", BIND(double[8], hal.fpga.arms[I].torque_constant), KT, \
                0, 1000, "N m/A or N/A", "Actuator torque (force) per motor ampere, gear included."),          \
      array_key("/hal/fpga/arms/" NAME "/current_limit_A", BIND(double[8], hal.fpga.arms[I].current_limit_A),    \
                "[5, 5, 5, 5, 5, 5, 5, 0]", 0, 6.25, "A",                                                        \
                "Command clamp and feedback limit per axis; 0 = no motor (never enabled)."),                   \
      int_key("/hal/fpga/arms/" NAME "/coupling_axis", BIND(int, hal.fpga.arms[I].coupling_axis), COUPLING_AXIS, 0, \
              4, "", "First axis of the 4x4 actuator-to-joint coupling block (identity elsewhere)."),           \
      array_key("/hal/fpga/arms/" NAME "/coupling", BIND(double[16], hal.fpga.arms[I].coupling), COUPLING, -100,  \
                100, "", "Actuator-to-joint position coupling block, row-major: q_joint = C q_actuator."),      \
      array_key("/hal/fpga/arms/" NAME "/servo_kp", BIND(double[8], hal.fpga.arms[I].servo_kp), KP, 0, 1e5,      \
                "N m/rad or N/m", "Proportional gain of the backend's joint servo (HOLD, POSITION, VELOCITY)."), \
      array_key("/hal/fpga/arms/" NAME "/servo_kd", BIND(double[8], hal.fpga.arms[I].servo_kd), KD, 0, 1e4,      \
                "N m s/rad or N s/m", "Derivative gain of the backend's joint servo."),                         \
      bool_key("/hal/fpga/arms/" NAME "/servo_gravity", BIND(bool, hal.fpga.arms[I].servo_gravity), "true",     \
               "The joint servo adds the gravity torques of the arm's model.")
#define CAN_ARM_ROWS(I, NAME, IFACE, NODE, COUNTS, VELOCITY, KT)                                          \
  string_key("/hal/socketcan/arms/" NAME "/interface", BIND(char[kCanInterfaceLength], hal.socketcan.arms[I].interface), \
             IFACE, "CAN interface (bus) of the arm's drives."),                                          \
      int_key("/hal/socketcan/arms/" NAME "/first_node", BIND(int, hal.socketcan.arms[I].first_node), NODE, 1, 127, \
              "", "CANopen node id of axis 0; axis i is first_node + i."),                                \
      array_key("/hal/socketcan/arms/" NAME "/counts_per_unit", BIND(double[8], hal.socketcan.arms[I].counts_per_unit), \
                COUNTS, 1, 1e9, "1/rad, 1/m", "Encoder counts per rad (revolute) or m (prismatic), per axis."), \
      array_key("/hal/socketcan/arms/" NAME "/velocity_lsb", BIND(double[8], hal.socketcan.arms[I].velocity_lsb), \
                VELOCITY, 1e-9, 1, "rad/s, m/s", "Velocity per bit of the feedback's 16-bit velocity, per axis."), \
      array_key("/hal/socketcan/arms/" NAME "/torque_per_amp", BIND(double[8], hal.socketcan.arms[I].torque_per_amp), \
                KT, 1e-6, 1000, "N m/A, N/A", "Joint effort per motor ampere (torque constant through the coupling)."), \
      number_key("/hal/socketcan/arms/" NAME "/current_lsb_A", BIND(double, hal.socketcan.arms[I].current_lsb_A), \
                 "0.0001", 1e-7, 1, "A", "Current per bit of the 16-bit current (feedback and torque target).")
#define kCanMtmCounts "[1e6, 1e6, 1e6, 1e6, 1e6, 1e6, 1e6, 1e6]"
#define kCanPsmCounts "[1e6, 1e6, 1e7, 1e6, 1e6, 1e6, 1e6, 1e6]"
#define kCanMtmVelocity "[5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4, 1e-3]"
#define kCanPsmVelocity "[5e-4, 5e-4, 2e-5, 5e-4, 5e-4, 5e-4, 5e-4, 5e-4]"

const ConfigKey kKeys[] = {
    enum_key("/hal/backend", BIND(HalBackend, hal.backend), kHalBackendNames, "\"sim\"",
             "Hardware backend: simulated robot, CAN drives, or FPGA register window."),

    string_key("/hal/fpga/device", BIND(char[kConfigPathLength], hal.fpga.device), "\"/dev/shm/suture-fpga\"",
               "Register window to mmap: a UIO device (/dev/uioN), a file, or a shared-memory object."),
    enum_key("/hal/fpga/clock", BIND(FpgaClock, hal.fpga.clock), kFpgaClockNames, "\"host\"",
             "The loop's clock: the host's CLOCK_MONOTONIC, or the boards' timestamp (an emulator's time)."),
    int_key("/hal/fpga/firmware_minor", BIND(int, hal.fpga.firmware_minor), "0", 0, 65535, "",
            "Lowest firmware minor version accepted (the major version is the register map's)."),
    number_key("/hal/fpga/watchdog_ms", BIND(double, hal.fpga.watchdog_ms), "30", 1, 1000, "ms",
               "Board watchdog: amplifiers off when no command is posted for this long."),
    number_key("/hal/fpga/board_clock_timeout_ms", BIND(double, hal.fpga.board_clock_timeout_ms), "100", 1, 10000,
               "ms", "With the board clock: wall time a wait may last before the boards count as stopped."),
    int_key("/hal/fpga/stale_reads", BIND(int, hal.fpga.stale_reads), "2", 0, 100, "reads",
            "Consecutive reads of an unchanged board timestamp tolerated (flagged stale) before a read fails."),
    number_key("/hal/fpga/pot_tolerance_rad", BIND(double, hal.fpga.pot_tolerance_rad), "0.0872664626", 0.001, 1,
               "rad", "Encoder-potentiometer disagreement allowed on a revolute actuator (and the largest encoder jump)."),
    number_key("/hal/fpga/pot_tolerance_m", BIND(double, hal.fpga.pot_tolerance_m), "0.005", 0.0001, 0.1, "m",
               "The same on a prismatic actuator."),
    number_key("/hal/fpga/pot_latency_ms", BIND(double, hal.fpga.pot_latency_ms), "10", 0, 1000, "ms",
               "How long a disagreement may last before it is an encoder fault."),
    int_key("/hal/fpga/current_violations", BIND(int, hal.fpga.current_violations), "100", 1, 100000, "reads",
            "Consecutive reads with a current feedback beyond its limit that power the arm off."),
    int_key("/hal/fpga/console_board", BIND(int, hal.fpga.console_board), "0", 0, 15, "",
            "Board whose digital inputs carry the console pedals and the head sensor."),
    FPGA_ARM_ROWS(0, "MTMR", "[0, 1]", "[40000, 40000, 40000, 20000, 20000, 20000, 10000, 10000]", "[3000, 3000, 3000, 3000, 3000, 3000, 3000, 3000]", "[32768, 32768, 32768, 32768, 32768, 32768, 32768, 32768]", "[0.6, 1.5, 0.6, 0.1, 0.03, 0.03, 0.01, 0]", "0", "[1, 0, 0, 0, 0, 1, 0, 0, 0, -1, 1, 0, 0, 0.6697, -0.6697, 1]", "[40, 60, 40, 2, 1, 1, 0.05, 0]", "[3, 5, 3, 0.04, 0.03, 0.02, 0.001, 0]"),
    FPGA_ARM_ROWS(1, "MTML", "[2, 3]", "[40000, 40000, 40000, 20000, 20000, 20000, 10000, 10000]", "[3000, 3000, 3000, 3000, 3000, 3000, 3000, 3000]", "[32768, 32768, 32768, 32768, 32768, 32768, 32768, 32768]", "[0.6, 1.5, 0.6, 0.1, 0.03, 0.03, 0.01, 0]", "0", "[1, 0, 0, 0, 0, 1, 0, 0, 0, -1, 1, 0, 0, 0.6697, -0.6697, 1]", "[40, 60, 40, 2, 1, 1, 0.05, 0]", "[3, 5, 3, 0.04, 0.03, 0.02, 0.001, 0]"),
    FPGA_ARM_ROWS(2, "PSM1", "[4, 5]", "[60000, 60000, 2000000, 10000, 10000, 10000, 10000, 10000]", "[3000, 3000, 200000, 3000, 3000, 3000, 3000, 3000]", "[32768, 32768, 8192, 32768, 32768, 32768, 32768, 32768]", "[1, 1, 3, 0.2, 0.2, 0.2, 0.2, 0]", "3", "[-1.5632, 0, 0, 0, 0, 1.0186, 0, 0, 0, -0.8306, 0.6089, 0.6089, 0, 0, -1.2177, 1.2177]", "[120, 120, 6000, 6, 6, 6, 6, 0]", "[6, 5, 200, 0.09, 0.09, 0.09, 0.09, 0]"),
    FPGA_ARM_ROWS(3, "PSM2", "[6, 7]", "[60000, 60000, 2000000, 10000, 10000, 10000, 10000, 10000]", "[3000, 3000, 200000, 3000, 3000, 3000, 3000, 3000]", "[32768, 32768, 8192, 32768, 32768, 32768, 32768, 32768]", "[1, 1, 3, 0.2, 0.2, 0.2, 0.2, 0]", "3", "[-1.5632, 0, 0, 0, 0, 1.0186, 0, 0, 0, -0.8306, 0.6089, 0.6089, 0, 0, -1.2177, 1.2177]", "[120, 120, 6000, 6, 6, 6, 6, 0]", "[6, 5, 200, 0.09, 0.09, 0.09, 0.09, 0]"),
    bool_key("/hal/fpga/emulator/lockstep", BIND(bool, hal.fpga.emulator.lockstep), "false",
             "Emulator: advance one control period per complete command post instead of running free."),
    number_key("/hal/fpga/emulator/update_hz", BIND(double, hal.fpga.emulator.update_hz), "4000", 100, 100000, "Hz",
               "Emulator, running free: how often the boards refresh their registers."),
    int_key("/hal/socketcan/bitrate_bps", BIND(int, hal.socketcan.bitrate_bps), "1000000", 10000, 1000000, "bit/s",
            "Bit rate of every CAN bus (CAN FD: the nominal rate of the arbitration phase); the bus-load check plans against it."),
    enum_key("/hal/socketcan/frame_format", BIND(CanFrameFormat, hal.socketcan.frame_format), kCanFrameFormatNames,
             "\"classic\"", "Cyclic frames: classic CAN (an 8-byte PDO per axis) or CAN FD (a packed frame per arm; every bus needs MTU 72)."),
    int_key("/hal/socketcan/fd/data_bitrate_bps", BIND(int, hal.socketcan.fd_data_bitrate_bps), "5000000", 10000,
            8000000, "bit/s", "CAN FD: bit rate of the data phase (bit-rate switching); at least /hal/socketcan/bitrate_bps."),
    bool_key("/hal/socketcan/fd/bit_rate_switch", BIND(bool, hal.socketcan.fd_bit_rate_switch), "true",
             "CAN FD: send the cyclic frames with BRS (data phase at data_bitrate_bps); false: all at the nominal rate."),
    enum_key("/hal/socketcan/slave_mode", BIND(CanSlaveMode, hal.socketcan.slave_mode), kCanSlaveModeNames,
             "\"position\"", "PSM drives' mode: cyclic synchronous position or velocity (masters: torque)."),
    int_key("/hal/socketcan/heartbeat_period_ms", BIND(int, hal.socketcan.heartbeat_period_ms), "100", 10, 10000,
            "ms", "Heartbeat producer time written to every node (object 0x1017) at start-up."),
    int_key("/hal/socketcan/heartbeat_timeout_ms", BIND(int, hal.socketcan.heartbeat_timeout_ms), "350", 20, 60000,
            "ms", "A node whose heartbeat is older than this is a fault (heartbeat consumer)."),
    int_key("/hal/socketcan/pdo_timeout_periods", BIND(int, hal.socketcan.pdo_timeout_periods), "3", 1, 100,
            "periods", "Consecutive periods without an axis' feedback PDO that make a fault (fewer: stale)."),
    number_key("/hal/socketcan/read_deadline_fraction", BIND(double, hal.socketcan.read_deadline_fraction), "0.5",
               0.05, 0.9, "", "How long read() waits for the feedback PDOs after SYNC, as a fraction of the period."),
    int_key("/hal/socketcan/startup_timeout_ms", BIND(int, hal.socketcan.startup_timeout_ms), "2000", 10, 60000,
            "ms", "Start-up: how long to wait for boot-up, SDO answers and drive state changes."),
    enum_key("/hal/socketcan/clock", BIND(CanClockSource, hal.socketcan.clock), kCanClockNames, "\"monotonic\"",
             "Loop clock: the wall clock (real time) or the SYNC count (lockstep with the drives, for emulators)."),
    int_key("/hal/socketcan/sync_read_timeout_ms", BIND(int, hal.socketcan.sync_read_timeout_ms), "1000", 1, 60000,
            "ms", "With the sync clock: how long read() waits for the feedback PDOs (wall time)."),
    CAN_ARM_ROWS(0, "MTMR", "\"vcan0\"", "1", kCanMtmCounts, kCanMtmVelocity, "[1, 1.6, 1, 0.16, 0.05, 0.05, 0.012, 0.012]"),
    CAN_ARM_ROWS(1, "MTML", "\"vcan1\"", "11", kCanMtmCounts, kCanMtmVelocity, "[1, 1.6, 1, 0.16, 0.05, 0.05, 0.012, 0.012]"),
    CAN_ARM_ROWS(2, "PSM1", "\"vcan0\"", "21", kCanPsmCounts, kCanPsmVelocity, "[1.8, 1.8, 5, 0.16, 0.16, 0.16, 0.16, 0.16]"),
    CAN_ARM_ROWS(3, "PSM2", "\"vcan1\"", "31", kCanPsmCounts, kCanPsmVelocity, "[1.8, 1.8, 5, 0.16, 0.16, 0.16, 0.16, 0.16]"),
    string_key("/hal/socketcan/io/interface", BIND(char[kCanInterfaceLength], hal.socketcan.io_interface),
               "\"vcan0\"", "CAN interface of the console IO node (pedals, head sensor)."),
    int_key("/hal/socketcan/io/node", BIND(int, hal.socketcan.io_node), "41", 1, 127, "",
            "CANopen node id of the console IO node."),
    int_key("/hal/socketcan/trocar/PSM1/node", BIND(int, hal.socketcan.trocar_node[0]), "42", 1, 127, "",
            "Node id of PSM1's trocar force sensor (on PSM1's bus)."),
    int_key("/hal/socketcan/trocar/PSM2/node", BIND(int, hal.socketcan.trocar_node[1]), "43", 1, 127, "",
            "Node id of PSM2's trocar force sensor (on PSM2's bus)."),
    number_key("/hal/socketcan/trocar/force_lsb_N", BIND(double, hal.socketcan.trocar_force_lsb_N), "0.001", 1e-6, 1,
               "N", "Force per bit of the trocar sensors' 16-bit readings."),

    number_key("/loop/rate_hz", BIND(double, loop.rate_hz), "1000", 50, 5000, "Hz",
               "Control loop rate."),
    int_key("/loop/max_consecutive_overruns", BIND(int, loop.max_consecutive_overruns), "10", 1,
            1000, "ticks", "Consecutive missed deadlines that latch a fault."),
    bool_key("/loop/realtime/enabled", BIND(bool, loop.realtime.enabled), "false",
             "Run the loop thread with SCHED_FIFO (needs the privilege)."),
    int_key("/loop/realtime/priority", BIND(int, loop.realtime.priority), "80", 1, 99, "",
            "SCHED_FIFO priority of the loop thread when realtime is enabled."),
    int_key("/loop/realtime/cpu", BIND(int, loop.realtime.cpu), "-1", -1, 255, "",
            "CPU the loop thread is pinned to; -1 = no affinity."),
    bool_key("/loop/realtime/lock_memory", BIND(bool, loop.realtime.lock_memory), "true",
             "Lock all memory (mlockall) before the loop starts, when realtime is enabled."),

    ARM_ROWS(0, "MTMR", "handle"),
    ARM_ROWS(1, "MTML", "handle"),
    ARM_ROWS(2, "PSM1", "tool_tip"),
    ARM_ROWS(3, "PSM2", "tool_tip"),

    array_key("/world/gravity_mps2", BIND(double[3], world.gravity_mps2), "[0, 0, -9.81]", -100,
              100, "m/s^2", "Gravity in the world frame."),

    int_key("/sim/seed", BIND(int, sim.seed), "1", 0, kIntMax, "",
            "Seed of every random source of the simulation (noise, scripted operator)."),
    int_key("/sim/substeps", BIND(int, sim.substeps), "1", 1, 100, "",
            "Integration steps of the simulated dynamics per control period."),
    bool_key("/sim/realtime", BIND(bool, sim.realtime), "false",
             "Pace the simulated clock to the wall clock; false runs as fast as possible."),
    bool_key("/sim/world", BIND(bool, sim.world), "true",
             "Simulate the tissue phantom, the needle in PSM1's jaw and the trocar force sensors."),
    number_key("/sim/phantom/marks_separation_m", BIND(double, sim.marks_separation_m), "0.012", 0.001, 0.0175, "m",
               "Distance between the phantom's two marked points (the stitch the study's subjects select)."),
    bool_key("/sim/grasp/slip", BIND(bool, sim.grasp_slip), "false",
             "The needle slips in the holder's jaw when the tissue's load at the grasp exceeds the jaw's friction "
             "(docs/sim_world.md, \"Grasp\"); false keeps the grasp rigid."),
    number_key("/sim/grasp/grip_force_n", BIND(double, sim.grasp_grip_force_n), "10", 0, 200, "N",
               "Normal force of each closed jaw face on the needle's wire."),
    number_key("/sim/grasp/friction_coefficient", BIND(double, sim.grasp_friction_coefficient), "0.3", 0, 2, "",
               "Coulomb friction coefficient of the jaw faces on the wire."),
    SIM_FRICTION_ROWS(0, "MTMR"),
    SIM_FRICTION_ROWS(1, "MTML"),
    SIM_FRICTION_ROWS(2, "PSM1"),
    SIM_FRICTION_ROWS(3, "PSM2"),
    number_key("/assist/friction/width_revolute_rad_per_s", BIND(double, assist.friction_width_revolute_rad_per_s),
               "0.01", 1e-5, 1, "rad/s", "Controller's nominal Coulomb velocity width of revolute joints (no file)."),
    number_key("/assist/friction/width_prismatic_m_per_s", BIND(double, assist.friction_width_prismatic_m_per_s),
               "0.001", 1e-6, 0.1, "m/s", "Controller's nominal Coulomb velocity width of prismatic joints (no file)."),
    path_key("/assist/friction/file", BIND(char[kConfigPathLength], assist.friction_file), nullptr,
             "Identified friction (suture identify friction); absent: the URDF <dynamics> and the widths above."),

    enum_key("/assist/insertion_paradigm", BIND(ParadigmChoice, assist.insertion_paradigm), kParadigmNames,
             "\"shared_mapping\"", "Paradigm that runs needle insertion (MTMR -> PSM1)."),
    enum_key("/assist/extraction_paradigm", BIND(ParadigmChoice, assist.extraction_paradigm), kParadigmNames,
             "\"shared_mapping\"", "Paradigm that runs needle extraction (MTML -> PSM2)."),
    string_key("/assist/passwords/selection", BIND(char[8], assist.selection_password), "\"RL\"",
               "Gripper password of stitch selection: R and L closures, prefix-free with the others."),
    string_key("/assist/passwords/insertion", BIND(char[8], assist.insertion_password), "\"RR\"",
               "Gripper password of needle insertion."),
    string_key("/assist/passwords/extraction", BIND(char[8], assist.extraction_password), "\"LL\"",
               "Gripper password of needle extraction."),
    number_key("/assist/password_timeout_s", BIND(double, assist.password_timeout_s), "2", 0.2, 30, "s",
               "A partial password is dropped after this long without a closure."),
    number_key("/assist/touch_threshold_N", BIND(double, assist.touch_threshold_N), "0.5", 0.1, 10, "N",
               "rho_s: slave force norm that counts as touching the tissue during selection."),
    number_key("/assist/touch_tissue_stiffness_N_per_m", BIND(double, assist.touch_tissue_stiffness_N_per_m), "0", 0,
               1e6, "N/m",
               "Tissue stiffness the touch corrects its indentation with (point moved back by force / k); 0: none."),
    number_key("/assist/needle_radius_m", BIND(double, assist.needle_radius_m), "0.00875", 0.002, 0.05, "m",
               "Needle radius r (GL-222: 17.5 mm external diameter)."),
    number_key("/assist/needle_grasp_angle_rad", BIND(double, assist.needle_grasp_angle_rad), "2.4", 0.5, 3.1,
               "rad", "Where PSM1 holds the needle: angle along the arc from the tip (controller's belief)."),
    number_key("/assist/insertion_angle_rad", BIND(double, assist.insertion_angle_rad), "0.15", 0, 1.5, "rad",
               "beta_i: path before the insertion point."),
    number_key("/assist/extraction_angle_rad", BIND(double, assist.extraction_angle_rad), "0.4", 0, 1.5, "rad",
               "beta_e: how far the tip is driven beyond the extraction point for the other arm."),
    number_key("/assist/needle_arc_rad", BIND(double, assist.needle_arc_rad), "3.14159265358979", 0.5, 6.2, "rad",
               "Arc of the needle (a half circle: pi). Extraction draws it through the arc less beta_e."),
    number_key("/assist/extraction_tail_margin_rad", BIND(double, assist.extraction_tail_margin_rad), "0.08", 0, 1,
               "rad", "Extraction goes on this far after the tail reaches the exit, so the tail clears the tissue."),
    number_key("/assist/extraction_grasp_sweep_rad", BIND(double, assist.extraction_grasp_sweep_rad), "0", 0, 6.2,
               "rad", "Arc one PSM2 grasp draws the needle before the operator regrasps further back; 0: one grasp draws it all."),
    number_key("/assist/insertion_grasp_sweep_rad", BIND(double, assist.insertion_grasp_sweep_rad), "0", 0, 6.2,
               "rad", "Arc of the insertion path one PSM1 grasp drives before the operator regrasps; 0: one grasp drives it all."),
    number_key("/assist/scale", BIND(double, assist.scale), "0.2", 0.01, 1, "",
               "s: slave displacement per master displacement (eqs. 3, 6, 10)."),
    number_key("/assist/insertion_stiffness_N_per_m", BIND(double, assist.insertion_stiffness_N_per_m), "300", 0,
               1000, "N/m", "k_d of the master fixture during insertion."),
    number_key("/assist/extraction_stiffness_N_per_m", BIND(double, assist.extraction_stiffness_N_per_m), "150",
               0, 1000, "N/m", "k_d of the master fixture during extraction."),
    number_key("/assist/stiffness_filter_gain_per_s", BIND(double, assist.stiffness_filter_gain_per_s), "2", 0.1,
               100, "1/s", "K_p of the stiffness filter k-dot = K_p (k_d - k)."),
    number_key("/assist/adaptation_threshold_N", BIND(double, assist.adaptation_threshold_N), "2", 0, 20, "N",
               "rho_m: element-wise master force below which the stitch frame does not adapt."),
    number_key("/assist/observer_gain_per_s", BIND(double, assist.observer_gain_per_s), "50", 1, 1000, "1/s",
               "K_I of the momentum observers (time constant 1/K_I)."),
    number_key("/assist/supervised_velocity_per_s", BIND(double, assist.supervised_velocity_per_s), "0.2", 0.01,
               5, "1/s", "Trapezoidal law of the supervised paradigm: peak d sigma / dt."),
    number_key("/assist/supervised_acceleration_per_s2", BIND(double, assist.supervised_acceleration_per_s2),
               "0.4", 0.01, 50, "1/s^2", "Trapezoidal law: peak d^2 sigma / dt^2."),
    number_key("/safety/workspace_margin_m", BIND(double, safety.workspace_margin_m), "0.05", 0, 1, "m",
               "Received poses and fixture references may lie this far beyond an arm's reach (URDF chain length)."),
    number_key("/safety/joint_position_tolerance_rad", BIND(double, safety.joint_position_tolerance_rad), "0.1", 0, 1,
               "rad", "Received joint positions may lie this far past the URDF limits (soft stops)."),
    number_key("/safety/joint_velocity_factor", BIND(double, safety.joint_velocity_factor), "2", 1, 10, "",
               "Received joint velocities up to this multiple of the URDF velocity limit (a hand backdrives faster)."),
    number_key("/safety/joint_effort_factor", BIND(double, safety.joint_effort_factor), "1.5", 1, 10, "",
               "Received joint efforts up to this multiple of the URDF effort limit (the drives clamp at it)."),
    number_key("/safety/hand_force_max_N", BIND(double, safety.hand_force_max_N), "200", 1, 10000, "N",
               "Largest force of a received operator wrench estimate (master state)."),
    number_key("/safety/hand_torque_max_N_m", BIND(double, safety.hand_torque_max_N_m), "20", 0.1, 1000, "N m",
               "Largest torque of a received operator wrench estimate (master state)."),
    number_key("/safety/joint_limit_margin_rad", BIND(double, safety.joint_limit_margin_rad), "0.02", 0, 0.5, "rad",
               "suture master: a fixture torque pushing a joint this close to its URDF limit outwards is refused."),
    bool_key("/safety/collision/enabled", BIND(bool, safety.collision.enabled), "false",
             "The collision monitor: the PSMs' URDF capsules against each other and the regions below, every tick. "
             "Off by default: the study's hand-over brings PSM2's jaws within the margin of PSM1's wrist (docs/ARCHITECTURE.md)."),
    number_key("/safety/collision/margin_m", BIND(double, safety.collision.margin_m), "0.003", 0, 0.05, "m",
               "A command bringing a pair closer than this is scaled to stop at it (a fault; the arms go on)."),
    number_key("/safety/collision/hard_limit_m", BIND(double, safety.collision.hard_limit_m), "0.001", 0, 0.05, "m",
               "A pair closer than this in the outgoing command: the safe state, latched (at most the margin)."),
    bool_key("/safety/collision/table/enabled", BIND(bool, safety.collision.table.enabled), "true",
             "Forbidden region 'table': the half-space below the table top."),
    array_key("/safety/collision/table/point_m", BIND(double[3], safety.collision.table.point_m), "[0, 0, -0.15]", -10,
              10, "m", "A point of the table top, world frame."),
    array_key("/safety/collision/table/normal", BIND(double[3], safety.collision.table.normal), "[0, 0, 1]", -1, 1, "",
              "Unit normal of the table top, pointing out of the table (world)."),
    string_key("/safety/collision/table/parts", BIND(char[kConfigNameLength], safety.collision.table.parts), "\"all\"",
               "The PSM <collision> names the table applies to, comma-separated, or all."),
    bool_key("/safety/collision/phantom/enabled", BIND(bool, safety.collision.phantom.enabled), "true",
             "Forbidden region 'phantom': an oriented box around the tissue phantom."),
    array_key("/safety/collision/phantom/center_m", BIND(double[3], safety.collision.phantom.center_m),
              "[0, 0, -0.135]", -10, 10, "m", "Centre of the phantom box, world frame."),
    array_key("/safety/collision/phantom/half_extents_m", BIND(double[3], safety.collision.phantom.half_extents_m),
              "[0.04, 0.04, 0.015]", 0.0001, 10, "m", "Half sizes of the phantom box along its axes."),
    array_key("/safety/collision/phantom/rpy_rad", BIND(double[3], safety.collision.phantom.rpy_rad), "[0, 0, 0]",
              -7, 7, "rad", "Orientation of the phantom box: R = Rz(y) Ry(p) Rx(r)."),
    number_key("/safety/collision/phantom/opening_half_width_m",
               BIND(double, safety.collision.phantom.opening_half_width_m), "0.03", 0, 10, "m",
               "Half width of the phantom's opening, a square through the box along its z axis, centred on the "
               "accepted stitch (the midpoint of its points), or under PSM1's tip while selecting or without one; 0: none."),
    string_key("/safety/collision/phantom/parts", BIND(char[kConfigNameLength], safety.collision.phantom.parts),
               "\"shaft\"", "The PSM <collision> names the phantom applies to (the jaws and wrist work on its surface)."),
    // A phase's timeout stays far below the 1000 s slot a trial owns on the study log's clock
    // (app/study/study_log.h), so a trial's events never reach the next trial's.
    int_key("/study/subjects", BIND(int, study.subjects), "30", 1, 100000, "",
            "suture study: virtual surgeons, each stitching once with every paradigm (--subjects overrides)."),
    number_key("/study/success_tolerance_m", BIND(double, study.success_tolerance_m), "0.002", 0.0001, 0.01, "m",
               "suture study: a stitch succeeds when the needle enters and leaves within this of the marks."),
    number_key("/study/phase_timeout_s", BIND(double, study.phase_timeout_s), "30", 1, 120, "s",
               "suture study: an insertion or extraction not completed in this long ends there, failed."),
    number_key("/study/spreads/grasp_offset", BIND(double, study.spread_grasp_offset), "1", 0, 10, "",
               "suture study: scale of the spread of the needle's place in PSM1's jaw (1 = docs/results.md, 0 = none)."),
    number_key("/study/spreads/touch", BIND(double, study.spread_touch), "1", 0, 10, "",
               "suture study: scale of the spread of the fingertip's landing point around a mark."),
    number_key("/study/spreads/start", BIND(double, study.spread_start), "1", 0, 10, "",
               "suture study: scale of the spread of the needle tip's start position and orientation."),
    number_key("/study/spreads/tremor", BIND(double, study.spread_tremor), "1", 0, 10, "",
               "suture study: scale of the physiological tremor force."),
    number_key("/study/spreads/judgement", BIND(double, study.spread_judgement), "1", 0, 10, "",
               "suture study: scale of the eye's errors (push direction, roll angle, the servo's error estimate)."),
};
constexpr int kKeyCount = static_cast<int>(sizeof(kKeys) / sizeof(kKeys[0]));

#undef ARM_ROWS
#undef FPGA_ARM_ROWS
#undef SIM_FRICTION_ROWS
#undef CAN_ARM_ROWS
#undef kCanMtmCounts
#undef kCanPsmCounts
#undef kCanMtmVelocity
#undef kCanPsmVelocity
#undef BIND

}  // namespace

const char* hal_backend_name(HalBackend backend) {
  int i = static_cast<int>(backend);
  return i >= 0 && i < 3 ? kHalBackendNames[i] : "?";
}

ConfigRows<Config> core_config_rows() { return ConfigRows<Config>{kKeys, kKeyCount}; }

}  // namespace suture
