#include "hal/fpga/fpga_backend.h"

#include <sched.h>

#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>

#include "core/model/dynamics.h"
#include "core/model/urdf_loader.h"
#include "core/robot/arm_set.h"
#include "hal/hal_adapter.h"
#include "hal/monotonic_clock.h"

namespace suture::fpga {
namespace {

// Conditions found by a read, per board and per axis.
enum : uint32_t {
  kBoardAbsent = 1u << 0,
  kBoardWrongId = 1u << 1,
  kBoardStopped = 1u << 2,
  kBoardWatchdog = 1u << 3,
  kBoardPowerLost = 1u << 4,
  kBoardRelayOpen = 1u << 5,
};
constexpr uint32_t kBoardUnreadable = kBoardAbsent | kBoardWrongId | kBoardStopped;
enum : uint32_t {
  kAxisDisagree = 1u << 0,  // encoder vs potentiometer, for the latency
  kAxisJump = 1u << 1,
  kAxisCurrent = 1u << 2,
  kAxisAmpFault = 1u << 3,
  kAxisAmpOff = 1u << 4,    // asked on in the last two posts, reads off
};

constexpr int kSnapshotSpins = 200;
constexpr int64_t kSnapshotTimeoutNs = 5000000;
constexpr int kClockAttempts = 20000;

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

void set_error(hal_error* error, const std::string& message) {
  if (error) std::snprintf(error->message, sizeof error->message, "fpga: %s", message.c_str());
}

std::string hex(uint32_t value) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%08X", value);
  return text;
}

// Whether the board has committed the latest post: WATCHDOG_STATUS echoes the low half of the
// last kick it took. Until then its STATUS says nothing yet about what that post asked for.
bool committed(uint32_t posted_kick, uint32_t watchdog_status) {
  return (watchdog_status >> kWatchdogLastKickShift) == (posted_kick & 0xFFFFu);
}

bool is_master(int arm) { return arm == HAL_ARM_MTMR || arm == HAL_ARM_MTML; }

// As on the simulated backend: applied only if every field its mode reads is finite.
bool command_is_valid(const hal_arm_output& cmd, int dof) {
  const double* fields[2] = {nullptr, nullptr};
  switch (cmd.mode) {
    case HAL_MODE_DISABLED:
    case HAL_MODE_HOLD:
      return true;
    case HAL_MODE_EFFORT:
      fields[0] = cmd.effort;
      break;
    case HAL_MODE_POSITION:
      fields[0] = cmd.position;
      fields[1] = cmd.velocity;
      break;
    case HAL_MODE_VELOCITY:
      fields[0] = cmd.velocity;
      break;
    default:
      return false;
  }
  for (const double* field : fields) {
    if (!field) continue;
    for (int i = 0; i < dof; ++i) {
      if (!std::isfinite(field[i])) return false;
    }
  }
  return true;
}

}  // namespace

FpgaBackendConfig fpga_backend_config_from(const Config& config, const FpgaConfig& fpga) {
  FpgaBackendConfig out;
  out.fpga = fpga;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    out.arm_present[a] = config.arms[a].present;
    std::snprintf(out.urdf[a], sizeof out.urdf[a], "%s", config.arms[a].urdf);
    for (int k = 0; k < 3; ++k) out.base_rpy_rad[a][k] = config.arms[a].base_rpy_rad[k];
  }
  for (int k = 0; k < 3; ++k) out.gravity_mps2[k] = config.world.gravity_mps2[k];
  out.control_rate_hz = config.loop.rate_hz;
  return out;
}

bool build_fpga_arms(const FpgaBackendConfig& config, FpgaArms* arms, std::string* error) {
  const Vec3 gravity_world(config.gravity_mps2[0], config.gravity_mps2[1], config.gravity_mps2[2]);
  int owner[kMaxBoards];
  for (int& o : owner) o = -1;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    arms->present[a] = config.arm_present[a];
    if (!arms->present[a]) continue;
    RobotModel& model = arms->model[a];
    LoadError load_error;
    if (!load_urdf(config.urdf[a], &model, &load_error)) {
      *error = std::string(hal_arm_name(a)) + ": " + load_error.message;
      return false;
    }
    const int expected = is_master(a) ? HAL_MTM_GRIPPER_AXIS + 1 : HAL_PSM_JAW_AXIS + 1;
    if (model.dof != expected) {
      *error = std::string(hal_arm_name(a)) + ": " + config.urdf[a] + " has " + std::to_string(model.dof) +
               " moving joints; expected " + std::to_string(expected);
      return false;
    }
    model.gravity_base = rotation_from_rpy(config.base_rpy_rad[a]).transpose() * gravity_world;
    bool prismatic[kArmAxes];
    joint_prismatic(model, prismatic);
    if (!build_arm_map(config.fpga.arms[a], hal_arm_name(a), model.dof, prismatic, &arms->map[a], error)) return false;
    for (int b = 0; b < arms->map[a].board_count; ++b) {
      const int number = arms->map[a].board[b];
      if (owner[number] >= 0) {
        *error = std::string("/hal/fpga/arms/") + hal_arm_name(a) + "/boards: board " + std::to_string(number) +
                 " already carries " + hal_arm_name(owner[number]) + "'s axes";
        return false;
      }
      owner[number] = a;
    }
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Opening.

FpgaBackend* FpgaBackend::create(const FpgaBackendConfig& config, hal_error* error) {
  FpgaBackend* backend = new FpgaBackend();
  if (!backend->open(config, error)) {
    delete backend;
    return nullptr;
  }
  return backend;
}

FpgaBackend::~FpgaBackend() { close_window(&window_); }

bool FpgaBackend::open(const FpgaBackendConfig& config, hal_error* error) {
  config_ = config;
  const FpgaConfig& fc = config_.fpga;
  if (!(config.control_rate_hz > 0.0)) {
    set_error(error, "control_rate_hz must be positive");
    return false;
  }
  period_s_ = 1.0 / config.control_rate_hz;
  pot_latency_ns_ = std::llround(fc.pot_latency_ms * 1e6);
  board_clock_timeout_ns_ = std::llround(fc.board_clock_timeout_ms * 1e6);
  std::string text;
  if (!build_fpga_arms(config_, &arms_, &text)) {
    set_error(error, text);
    return false;
  }
  if (fc.console_board < 0 || fc.console_board >= kMaxBoards) {
    set_error(error, "/hal/fpga/console_board: " + std::to_string(fc.console_board) + " is not a board number");
    return false;
  }

  // The boards in use, ascending: the order of every read and of the post.
  int arm_of[kMaxBoards], first_axis[kMaxBoards], axes_on[kMaxBoards];
  bool used[kMaxBoards] = {};
  for (int b = 0; b < kMaxBoards; ++b) arm_of[b] = -1, first_axis[b] = axes_on[b] = 0;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!arms_.present[a]) continue;
    const ArmMap& m = arms_.map[a];
    for (int b = 0; b < m.board_count; ++b) {
      used[m.board[b]] = true;
      arm_of[m.board[b]] = a;
      first_axis[m.board[b]] = b * kAxesPerBoard;
      const int remaining = m.axes - b * kAxesPerBoard;
      axes_on[m.board[b]] = remaining < kAxesPerBoard ? remaining : kAxesPerBoard;
    }
    ArmState& state = arm_[a];
    state.servo.axes = m.axes;
    state.servo.gravity = fc.arms[a].servo_gravity;
    for (int i = 0; i < m.axes; ++i) {
      state.servo.kp[i] = fc.arms[a].servo_kp[i];
      state.servo.kd[i] = fc.arms[a].servo_kd[i];
      state.disagree_since[i] = -1;
    }
  }
  used[fc.console_board] = true;
  int last_board = 0;
  for (int& index : board_index_) index = -1;
  for (int b = 0; b < kMaxBoards; ++b) {
    if (!used[b]) continue;
    board_index_[b] = board_count_;
    BoardState& state = board_[board_count_++];
    state.number = b;
    state.arm = arm_of[b];
    state.first_axis = first_axis[b];
    state.axes = axes_on[b];
    last_board = b;
  }

  if (!open_window(fc.device, window_bytes(last_board), &window_, &text)) {
    set_error(error, text);
    return false;
  }
  if (!check_identity(error)) return false;

  // Each board: its watchdog period, no current, nothing enabled. No kick: nothing is committed
  // before the first write().
  const uint32_t period_us = static_cast<uint32_t>(std::llround(fc.watchdog_ms * 1000.0));
  for (int k = 0; k < board_count_; ++k) {
    const uint32_t base = board_offset(board_[k].number);
    for (int s = 0; s < kAxesPerBoard; ++s) store(window_.base, base + current_command_register(s), kCurrentZero);
    store(window_.base, base + kRegControl, 0);
    store(window_.base, base + kRegWatchdogPeriod, period_us);
    // The first kick must differ from whatever a previous controller left there.
    const uint32_t left = load(window_.base, base + kRegWatchdogKick);
    if (left > kick_) kick_ = left;
  }
  fence_release();
  return true;
}

bool FpgaBackend::check_identity(hal_error* error) {
  const volatile uint8_t* w = window_.base;
  const std::string where = std::string(config_.fpga.device) + ": ";
  const uint32_t map_id = load_acquire(w, kRegMapId);
  if (map_id == kAllOnes) {
    set_error(error, where + "no board answers: MAP_ID at 0x000 reads all ones");
    return false;
  }
  if (map_id != kMapId) {
    set_error(error, where + "MAP_ID at 0x000 reads " + hex(map_id) + ", expected " + hex(kMapId) +
                         " (\"FPGA\"): not a register window of this map, or the emulator has not started");
    return false;
  }
  const uint32_t version = load(w, kRegMapVersion);
  if (firmware_major(version) != firmware_major(kMapVersion)) {
    set_error(error, where + "MAP_VERSION at 0x004 reads " + hex(version) + ", this backend implements map " +
                         std::to_string(firmware_major(kMapVersion)) + ".x");
    return false;
  }
  for (int k = 0; k < board_count_; ++k) {
    const BoardState& board = board_[k];
    const uint32_t base = board_offset(board.number);
    std::string name = "board " + std::to_string(board.number);
    if (board.arm >= 0) {
      name += std::string(" (") + hal_arm_name(board.arm) + " axes " + std::to_string(board.first_axis) + "-" +
              std::to_string(board.first_axis + board.axes - 1) + ")";
    } else {
      name += " (console inputs)";
    }
    char at[48];
    std::snprintf(at, sizeof at, " at 0x%03X", base + kRegBoardId);
    const uint32_t id = load(w, base + kRegBoardId);
    if (id == kAllOnes) {
      set_error(error, where + name + " absent: BOARD_ID" + at + " reads all ones");
      return false;
    }
    if (id != board_id_word(board.number)) {
      set_error(error, where + name + ": BOARD_ID" + at + " reads " + hex(id) + ", expected " +
                           hex(board_id_word(board.number)));
      return false;
    }
    const uint32_t firmware = load(w, base + kRegFirmware);
    char version_text[32];
    std::snprintf(version_text, sizeof version_text, "%u.%u", firmware_major(firmware), firmware_minor(firmware));
    std::snprintf(at, sizeof at, " (FIRMWARE at 0x%03X)", base + kRegFirmware);
    if (firmware == kAllOnes || firmware_major(firmware) != kFirmwareMajor) {
      set_error(error, where + name + ": firmware " + version_text + at + " implements another register map; " +
                           "this backend needs " + std::to_string(kFirmwareMajor) + ".x");
      return false;
    }
    if (static_cast<int>(firmware_minor(firmware)) < config_.fpga.firmware_minor) {
      set_error(error, where + name + ": firmware " + version_text + at + " is older than " +
                           std::to_string(kFirmwareMajor) + "." + std::to_string(config_.fpga.firmware_minor) +
                           " (/hal/fpga/firmware_minor)");
      return false;
    }
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Reading.

bool FpgaBackend::read_snapshot(int64_t* clock_ns) {
  const volatile uint8_t* w = window_.base;
  int64_t started = 0;
  for (int attempt = 0;; ++attempt) {
    // A board updates in microseconds; an emulator's thread may be preempted mid-update, so
    // after a short spin the writer gets the processor, up to kSnapshotTimeoutNs in all.
    if (attempt >= kSnapshotSpins) {
      if (attempt == kSnapshotSpins) started = monotonic_now_ns();
      else if (monotonic_now_ns() - started > kSnapshotTimeoutNs) return false;
      sched_yield();
    }
    const uint32_t before = load_acquire(w, kRegSnapshotSeq);
    // All ones: the bridge is gone; the copy shows it board by board (BOARD_ID all ones).
    if ((before & 1u) && before != kAllOnes) {
      cpu_relax();
      continue;
    }
    const uint32_t clock_lo = load(w, kRegClockLo), clock_hi = load(w, kRegClockHi);
    for (int k = 0; k < board_count_; ++k) {
      const uint32_t base = board_offset(board_[k].number);
      RawBoard& raw = raw_[k];
      raw.id = load(w, base + kRegBoardId);
      raw.firmware = load(w, base + kRegFirmware);
      raw.status = load(w, base + kRegStatus);
      raw.digital_in = load(w, base + kRegDigitalIn);
      raw.time_lo = load(w, base + kRegTimeLo);
      raw.time_hi = load(w, base + kRegTimeHi);
      raw.watchdog_status = load(w, base + kRegWatchdogStatus);
      raw.aux_status = load(w, base + kRegAuxStatus);
      for (int s = 0; s < board_[k].axes; ++s) {
        raw.axis[s].encoder = load(w, base + axis_register(s, kAxisEncoderPosition));
        raw.axis[s].velocity = load(w, base + axis_register(s, kAxisEncoderVelocity));
        raw.axis[s].current = load(w, base + axis_register(s, kAxisCurrentFeedback));
        raw.axis[s].pot = load(w, base + axis_register(s, kAxisPotentiometer));
      }
      raw.aux0 = load(w, base + kRegAux0);
      raw.aux1 = load(w, base + kRegAux1);
    }
    fence_acquire();
    if (load(w, kRegSnapshotSeq) == before) {
      *clock_ns = join_time(clock_lo, clock_hi);
      return true;
    }
  }
}

void FpgaBackend::event(const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::vsnprintf(message_, sizeof message_, format, args);
  va_end(args);
}

void FpgaBackend::trip(int arm) { arm_[arm].tripped = true; }

void FpgaBackend::check_board(BoardState& board, const RawBoard& raw, int64_t) {
  uint32_t conditions = 0;
  if (raw.id == kAllOnes) {
    conditions |= kBoardAbsent;
  } else if (raw.id != board_id_word(board.number)) {
    conditions |= kBoardWrongId;
  } else {
    const int64_t time = join_time(raw.time_lo, raw.time_hi);
    board.stale_reads = board.last_time >= 0 && time == board.last_time ? board.stale_reads + 1 : 0;
    board.last_time = time;
    if (board.stale_reads > config_.fpga.stale_reads) conditions |= kBoardStopped;
    if (raw.status & kStatusWatchdogExpired) conditions |= kBoardWatchdog;
    const bool power_asked = board.power_requested && committed(board.posted_kick, raw.watchdog_status);
    if ((raw.status & kStatusPowerFault) || (power_asked && !(raw.status & kStatusPowerGood))) {
      conditions |= kBoardPowerLost;
    }
    if (!(raw.status & kStatusSafetyRelay)) conditions |= kBoardRelayOpen;
  }
  const uint32_t rising = conditions & ~board.conditions;
  board.conditions = conditions;
  if (!rising) return;
  const char* arm = board.arm >= 0 ? hal_arm_name(board.arm) : "console";
  if (rising & kBoardAbsent) {
    event("board %d (%s): absent, its registers read all ones", board.number, arm);
  } else if (rising & kBoardWrongId) {
    event("board %d (%s): BOARD_ID at 0x%03X reads 0x%08X", board.number, arm, board_offset(board.number), raw.id);
  } else if (rising & kBoardStopped) {
    event("board %d (%s): registers not updated for %d reads (timestamp %.6f s)", board.number, arm,
          board.stale_reads, board.last_time * 1e-9);
  } else if (rising & kBoardWatchdog) {
    event("board %d (%s): watchdog expired: amplifiers off (no command within %.0f ms)", board.number, arm,
          config_.fpga.watchdog_ms);
  } else if (rising & kBoardPowerLost) {
    event("board %d (%s): motor power lost", board.number, arm);
  } else if (rising & kBoardRelayOpen) {
    event("board %d (%s): safety relay open (emergency stop)", board.number, arm);
  }
}

void FpgaBackend::convert_arm(int a, int64_t time, hal_arm_input& out) {
  const ArmMap& m = arms_.map[a];
  ArmState& state = arm_[a];
  const FpgaConfig& fc = config_.fpga;
  double qd_actuator[kArmAxes], pot[kArmAxes], current[kArmAxes], torque_actuator[kArmAxes], effort[kArmAxes];
  for (int i = 0; i < m.axes; ++i) {
    const RawAxis& raw = raw_[board_index_[m.board_of(i)]].axis[ArmMap::slot_of(i)];
    state.q_actuator[i] = decode_encoder(raw.encoder, m.encoder_cpu[i]);
    qd_actuator[i] = decode_velocity(raw.velocity, m.encoder_cpu[i]);
    pot[i] = decode_pot(raw.pot, m.pot_cpu[i], m.pot_offset[i]);
    current[i] = decode_current(raw.current, m.dac_cpa[i]);
    torque_actuator[i] = m.driven[i] ? m.torque_constant[i] * current[i] : 0.0;
  }
  joint_from_actuator(m, state.q_actuator, state.q);
  joint_from_actuator(m, qd_actuator, state.qd);
  joint_torque_from_actuator(m, torque_actuator, effort);

  bool cause = false;
  state.condition_active = false;
  for (int i = 0; i < m.axes; ++i) {
    const int board_index = board_index_[m.board_of(i)];
    const BoardState& board = board_[board_index];
    const RawBoard& raw = raw_[board_index];
    const int slot = ArmMap::slot_of(i);
    const double tolerance = m.prismatic[i] ? fc.pot_tolerance_m : fc.pot_tolerance_rad;
    const char* unit = m.prismatic[i] ? "m" : "rad";
    uint32_t conditions = 0;
    const double disagreement = std::fabs(state.q_actuator[i] - pot[i]);
    if (!(disagreement <= tolerance)) {
      if (state.disagree_since[i] < 0) state.disagree_since[i] = time;
      if (time - state.disagree_since[i] >= pot_latency_ns_) conditions |= kAxisDisagree;
    } else {
      state.disagree_since[i] = -1;
    }
    const double jump = state.has_previous ? std::fabs(state.q_actuator[i] - state.previous_actuator[i]) : 0.0;
    if (!(jump <= tolerance)) conditions |= kAxisJump;
    if (m.driven[i] && std::fabs(current[i]) > m.current_limit[i] + 1.0 / m.dac_cpa[i]) {
      if (++state.current_violations[i] > fc.current_violations) conditions |= kAxisCurrent;
    } else {
      state.current_violations[i] = 0;
    }
    if (raw.status & (1u << (kStatusAmpFaultShift + slot))) conditions |= kAxisAmpFault;
    const uint32_t slot_bit = 1u << slot;
    if ((board.requested_amps & slot_bit) && committed(board.posted_kick, raw.watchdog_status) &&
        !(raw.status & (1u << (kStatusAmpEnabledShift + slot))) && !(board.conditions & kBoardWatchdog) &&
        !(board.conditions & kBoardPowerLost) && !(board.conditions & kBoardRelayOpen)) {
      conditions |= kAxisAmpOff;
    }
    const uint32_t rising = conditions & ~state.axis_conditions[i];
    state.axis_conditions[i] = conditions;
    if (rising & kAxisJump) {
      event("%s axis %d (board %d slot %d): encoder jumped by %.4f %s in one read", hal_arm_name(a), i, board.number, slot,
            jump, unit);
    } else if (rising & kAxisDisagree) {
      event("%s axis %d (board %d slot %d): encoder and potentiometer disagree by %.4f %s for %.0f ms", hal_arm_name(a), i,
            board.number, slot, disagreement, unit, fc.pot_latency_ms);
    } else if (rising & kAxisCurrent) {
      event("%s axis %d (board %d slot %d): current feedback %.2f A beyond %.2f A for %d consecutive reads",
            hal_arm_name(a), i, board.number, slot, current[i], m.current_limit[i], state.current_violations[i]);
    } else if (rising & kAxisAmpFault) {
      event("%s axis %d (board %d slot %d): amplifier fault", hal_arm_name(a), i, board.number, slot);
    } else if (rising & kAxisAmpOff) {
      event("%s axis %d (board %d slot %d): amplifier off though enabled", hal_arm_name(a), i, board.number, slot);
    }
    if (conditions) cause = true;
    if (board.conditions & (kBoardWatchdog | kBoardPowerLost | kBoardRelayOpen)) cause = true;

    uint32_t status = 0;
    if (conditions & (kAxisDisagree | kAxisJump)) status |= HAL_AXIS_ENCODER_FAULT;
    if (conditions & (kAxisAmpFault | kAxisAmpOff)) status |= HAL_AXIS_AMPLIFIER_FAULT;
    if (conditions & kAxisCurrent) status |= HAL_AXIS_CURRENT_LIMIT;
    const uint32_t limits = raw.digital_in >> kDinLimitNegShift | raw.digital_in >> kDinLimitPosShift;
    if (limits & slot_bit) status |= HAL_AXIS_LIMIT_SWITCH;
    if (board.stale_reads > 0) status |= HAL_AXIS_STALE;
    out.axis_status[i] = status;
    out.position[i] = state.q[i];
    out.velocity[i] = state.qd[i];
    out.effort[i] = effort[i];

    if (conditions & (kAxisDisagree | kAxisJump)) active_ |= HAL_FAULT_SENSOR;
    if (conditions & (kAxisCurrent | kAxisAmpFault | kAxisAmpOff)) active_ |= HAL_FAULT_AMPLIFIER;
    state.previous_actuator[i] = state.q_actuator[i];
  }
  state.has_previous = true;
  state.condition_active = cause;
  if (cause) trip(a);
  // Held safe while the controller asks for the arm: its amplifiers are off though enabled.
  if (state.tripped && state.has_command && state.command.amplifier_enable && state.command.mode != HAL_MODE_DISABLED) {
    for (int i = 0; i < m.axes; ++i) {
      if (m.driven[i]) out.axis_status[i] |= HAL_AXIS_AMPLIFIER_FAULT;
    }
  }
  out.present = 1;
  out.axis_count = static_cast<uint8_t>(m.axes);
}

int FpgaBackend::read(hal_input_frame* in) {
  int64_t clock = 0;
  const bool consistent = read_snapshot(&clock);
  const int64_t time = config_.fpga.clock == FpgaClock::kBoard ? clock : monotonic_now_ns();
  active_ = 0;
  bool failed = !consistent;
  if (!consistent) {
    if (!read_failed_) {
      event("snapshot: SNAPSHOT_SEQ at 0x010 did not settle within %.0f ms", kSnapshotTimeoutNs * 1e-6);
    }
  } else {
    for (int k = 0; k < board_count_; ++k) {
      BoardState& board = board_[k];
      check_board(board, raw_[k], clock);
      if (board.conditions & kBoardUnreadable) failed = true;
      if (board.conditions & kBoardWatchdog) active_ |= HAL_FAULT_WATCHDOG;
      if (board.conditions & kBoardPowerLost) active_ |= HAL_FAULT_POWER;
      if (board.conditions & kBoardRelayOpen) active_ |= HAL_FAULT_EMERGENCY_STOP;
    }
  }
  if (failed) {
    active_ |= HAL_FAULT_COMMUNICATION;
    latched_ |= active_;
    read_failed_ = true;
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      if (arms_.present[a]) trip(a);
    }
    // The last good values, every axis stale: something to hold the safe state against.
    *in = last_frame_;
    in->sequence = ++sequence_;
    in->timestamp_ns = time;
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      for (int i = 0; i < HAL_MAX_AXES; ++i) in->arm[a].axis_status[i] |= HAL_AXIS_STALE;
    }
    return -1;
  }
  read_failed_ = false;

  hal_input_frame& frame = *in;
  std::memset(&frame, 0, sizeof frame);
  frame.sequence = ++sequence_;
  frame.timestamp_ns = time;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (arms_.present[a]) convert_arm(a, clock, frame.arm[a]);
  }
  const uint32_t din = raw_[board_index_[config_.fpga.console_board]].digital_in;
  hal_console& console = frame.console;
  console.clutch = (din & kDinClutch) != 0;
  console.camera = (din & kDinCamera) != 0;
  console.camera_minus = (din & kDinCameraMinus) != 0;
  console.camera_plus = (din & kDinCameraPlus) != 0;
  console.bicoag = (din & kDinBicoag) != 0;
  console.coag = (din & kDinCoag) != 0;
  console.operator_present = (din & kDinHeadSensor) != 0;
  const int psm[2] = {HAL_ARM_PSM1, HAL_ARM_PSM2};
  for (int p = 0; p < 2; ++p) {
    if (!arms_.present[psm[p]]) continue;
    const RawBoard& raw = raw_[board_index_[arms_.map[psm[p]].board[0]]];
    frame.trocar[p].valid = (raw.aux_status & kAuxValid) != 0;
    frame.trocar[p].force[0] = decode_aux_force(raw.aux0);
    frame.trocar[p].force[1] = decode_aux_force(raw.aux1);
  }
  latched_ |= active_;
  last_frame_ = frame;
  return 0;
}

// ---------------------------------------------------------------------------------------------
// Writing.

int FpgaBackend::write(const hal_output_frame* out) {
  uint16_t dac[kMaxBoards][kAxesPerBoard];
  uint32_t control[kMaxBoards];
  for (int k = 0; k < board_count_; ++k) {
    control[k] = 0;
    for (int s = 0; s < kAxesPerBoard; ++s) dac[k][s] = static_cast<uint16_t>(kCurrentZero);
  }
  bool rejected = false;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!arms_.present[a]) continue;
    const ArmMap& m = arms_.map[a];
    ArmState& state = arm_[a];
    const hal_arm_output& cmd = out->arm[a];
    if (command_is_valid(cmd, m.axes)) {
      state.command = cmd;
      state.has_command = true;
    } else {
      ++protocol_errors_;
      latched_ |= HAL_FAULT_PROTOCOL;
      rejected = true;
      event("%s: command not applied: unknown mode or a non-finite value", hal_arm_name(a));
    }
    const bool asked = state.has_command && state.command.amplifier_enable && state.command.mode != HAL_MODE_DISABLED;
    // Commanded disabled: the controller has seen the fault; once its cause has gone the arm may be enabled again.
    if (!asked && state.tripped && !state.condition_active && !read_failed_) state.tripped = false;
    const bool enabled = asked && !state.tripped && !read_failed_;

    double gravity[kArmAxes] = {};
    if (enabled && state.servo.gravity && servo_mode(state.command.mode)) {
      JointVector q(m.axes), g(m.axes);
      for (int i = 0; i < m.axes; ++i) q[i] = state.q[i];
      gravity_torques(arms_.model[a], state.workspace, q, g);
      for (int i = 0; i < m.axes; ++i) gravity[i] = g[i];
    }
    double tau[kArmAxes] = {}, torque_actuator[kArmAxes];
    servo_efforts(state.servo, arms_.model[a], state.command, enabled, state.q, state.qd, gravity, period_s_, tau);
    actuator_torque_from_joint(m, tau, torque_actuator);
    for (int i = 0; i < m.axes; ++i) {
      const int k = board_index_[m.board_of(i)];
      const int slot = ArmMap::slot_of(i);
      if (!asked) control[k] |= kControlClearFaults;
      if (!enabled || !m.driven[i]) continue;
      double amperes = torque_actuator[i] / m.torque_constant[i];
      const double limit = m.current_limit[i];
      amperes = amperes > limit ? limit : (amperes < -limit ? -limit : amperes);
      dac[k][slot] = static_cast<uint16_t>(encode_current(amperes, m.dac_cpa[i]));
      control[k] |= kControlPowerRequest | 1u << (kControlAmpEnableShift + slot);
    }
  }
  protocol_error_active_ = rejected;
  post(dac, control);
  return 0;
}

void FpgaBackend::post(const uint16_t (*dac)[kAxesPerBoard], const uint32_t* control) {
  volatile uint8_t* w = window_.base;
  for (int k = 0; k < board_count_; ++k) {
    BoardState& board = board_[k];
    const uint32_t base = board_offset(board.number);
    for (int s = 0; s < kAxesPerBoard; ++s) store(w, base + current_command_register(s), dac[k][s]);
    store(w, base + kRegControl, control[k]);
    board.requested_amps = control[k] >> kControlAmpEnableShift & 0xFu;
    board.power_requested = (control[k] & kControlPowerRequest) != 0;
  }
  // The kicks last: each commits what its board was just posted.
  fence_release();
  ++kick_;
  for (int k = 0; k < board_count_; ++k) {
    store(w, board_offset(board_[k].number) + kRegWatchdogKick, kick_);
    board_[k].posted_kick = kick_;
  }
}

// ---------------------------------------------------------------------------------------------
// Clock and faults.

int64_t FpgaBackend::now_ns() {
  if (config_.fpga.clock == FpgaClock::kHost) return monotonic_now_ns();
  const volatile uint8_t* w = window_.base;
  for (int attempt = 0; attempt < kClockAttempts; ++attempt) {
    const uint32_t before = load_acquire(w, kRegSnapshotSeq);
    if ((before & 1u) && before != kAllOnes) {
      if (attempt >= kSnapshotSpins) sched_yield();
      cpu_relax();
      continue;
    }
    const uint32_t lo = load(w, kRegClockLo), hi = load(w, kRegClockHi);
    fence_acquire();
    if (load(w, kRegSnapshotSeq) == before) return join_time(lo, hi);
  }
  return join_time(load(w, kRegClockLo), load(w, kRegClockHi));
}

void FpgaBackend::sleep_until(int64_t deadline_ns) {
  if (config_.fpga.clock == FpgaClock::kHost) {
    monotonic_sleep_until_ns(deadline_ns);
    return;
  }
  // The board clock: spin briefly (an emulator in lockstep answers within microseconds), then
  // yield, then poll gently; give up after the timeout (the boards have stopped).
  const int64_t wall_start = monotonic_now_ns();
  for (int spin = 0;; ++spin) {
    if (now_ns() >= deadline_ns) return;
    if (spin < 200) {
      cpu_relax();
      continue;
    }
    const int64_t waited = monotonic_now_ns() - wall_start;
    if (waited > board_clock_timeout_ns_) return;
    if (waited < 1000000) {
      sched_yield();
    } else {
      monotonic_sleep_ns(20000);
    }
  }
}

void FpgaBackend::faults(hal_fault_report* report) {
  uint32_t active = active_;
  if (protocol_error_active_) active |= HAL_FAULT_PROTOCOL;
  latched_ |= active;
  report->active = active;
  report->latched = latched_;
  report->protocol_errors = protocol_errors_;
  std::snprintf(report->last_message, sizeof report->last_message, "%s", message_);
}

void FpgaBackend::capabilities(hal_capabilities* caps) const {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!arms_.present[a]) continue;
    caps->arms |= 1u << a;
    caps->modes[a] = (1u << HAL_MODE_DISABLED) | (1u << HAL_MODE_HOLD) | (1u << HAL_MODE_EFFORT) | (1u << HAL_MODE_POSITION) | (1u << HAL_MODE_VELOCITY);
  }
  caps->min_period_ns = caps->max_period_ns = std::llround(1e9 / config_.control_rate_hz);
}

FpgaBackend* fpga_backend(hal_backend* backend) { return reinterpret_cast<FpgaBackend*>(backend); }
hal_backend* as_hal_backend(FpgaBackend* backend) { return reinterpret_cast<hal_backend*>(backend); }

}  // namespace suture::fpga

namespace {

struct FpgaHal : suture::hal::MemberOps<suture::fpga::FpgaBackend, suture::fpga::FpgaBackendConfig> {
  static constexpr const char* kName = "fpga";
  static constexpr const char* kConfigName = "an FpgaBackendConfig";
};

}  // namespace

extern "C" const hal_methods fpga_hal_methods = suture::hal::hal_methods_of<FpgaHal>();
