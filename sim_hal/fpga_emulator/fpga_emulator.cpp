#include "sim_hal/fpga_emulator/fpga_emulator.h"

#include <sched.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <unistd.h>

#include "hal/monotonic_clock.h"

namespace suture::sim {
namespace {

using namespace suture::fpga;

const char* const kFaultNames[] = {"stop_updating",   "flip_encoder",    "pot_disagreement",
                                   "power_loss",      "amplifier_fault", "current_runaway",
                                   "safety_relay_open"};
static_assert(sizeof kFaultNames / sizeof kFaultNames[0] == static_cast<size_t>(FpgaFaultKind::kCount),
              "one name a fault");

bool board_wide(FpgaFaultKind kind) {
  return kind == FpgaFaultKind::kStopUpdating || kind == FpgaFaultKind::kPowerLoss ||
         kind == FpgaFaultKind::kSafetyRelayOpen;
}

}  // namespace

const char* fpga_fault_name(FpgaFaultKind kind) {
  const int i = static_cast<int>(kind);
  return i >= 0 && i < static_cast<int>(FpgaFaultKind::kCount) ? kFaultNames[i] : "?";
}

bool fpga_fault_from_name(const char* name, FpgaFaultKind* kind) {
  for (int i = 0; i < static_cast<int>(FpgaFaultKind::kCount); ++i) {
    if (name && std::strcmp(name, kFaultNames[i]) == 0) {
      *kind = static_cast<FpgaFaultKind>(i);
      return true;
    }
  }
  return false;
}

FpgaEmulatorSetup fpga_emulator_setup_from(const Config& config, const SimConfig& sim, const FpgaConfig& fpga) {
  FpgaEmulatorSetup setup;
  setup.boards = fpga_backend_config_from(config, fpga);
  setup.sim = sim_backend_config_from(config, sim);
  setup.sim.with_world = sim.world;
  setup.lockstep = fpga.emulator.lockstep;
  setup.update_hz = fpga.emulator.update_hz;
  return setup;
}

FpgaEmulator* FpgaEmulator::create(const FpgaEmulatorSetup& setup, std::string* error) {
  FpgaEmulator* emulator = new FpgaEmulator();
  if (!emulator->open(setup, error)) {
    delete emulator;
    return nullptr;
  }
  return emulator;
}

bool FpgaEmulator::open(const FpgaEmulatorSetup& setup, std::string* error) {
  setup_ = setup;
  if (!build_fpga_arms(setup_.boards, &arms_, error)) return false;
  if (!(setup_.update_hz > 0.0) || !(setup_.boards.control_rate_hz > 0.0)) {
    *error = "update_hz and the control rate must be positive";
    return false;
  }
  period_ns_ = std::llround(1e9 / setup_.boards.control_rate_hz);
  update_ns_ = setup_.lockstep ? period_ns_ : std::llround(1e9 / setup_.update_hz);
  console_board_ = setup_.boards.fpga.console_board;
  if (console_board_ < 0 || console_board_ >= kMaxBoards) {
    *error = "/hal/fpga/console_board: not a board number";
    return false;
  }
  int last = console_board_;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (arms_.present[a] != setup_.sim.arms[a].present) {
      *error = std::string(arm_name(a)) + ": present for the boards but not in the simulation, or the other way";
      return false;
    }
    if (!arms_.present[a]) continue;
    const ArmMap& m = arms_.map[a];
    for (int k = 0; k < m.board_count; ++k) {
      Board& b = boards_[m.board[k]];
      b.present = true;
      b.arm = a;
      b.first_axis = k * kAxesPerBoard;
      b.axes = m.axes - b.first_axis < kAxesPerBoard ? m.axes - b.first_axis : kAxesPerBoard;
      if (m.board[k] > last) last = m.board[k];
    }
  }
  boards_[console_board_].present = true;
  slots_ = last + 1;

  SimBackendConfig sim_config = setup_.sim;
  sim_config.watchdog_timeout_ns = 0;  // the boards' watchdogs stand in for it
  sim_config.control_rate_hz = setup_.boards.control_rate_hz;
  hal_error sim_error{};
  sim_ = SimBackend::create(sim_config, &sim_error);
  if (!sim_) {
    *error = std::string("simulation: ") + sim_error.message;
    return false;
  }
  if (!create_window(setup_.boards.fpga.device, window_bytes(last), &window_, error)) return false;

  volatile uint8_t* w = window_.base;
  // Absent slots read all ones; MAP_ID goes last, when everything else is in place.
  for (uint32_t offset = kBoardBase; offset < window_.mapped_bytes; offset += 4) store(w, offset, kAllOnes);
  store(w, kRegMapVersion, kMapVersion);
  store(w, kRegBoardSlots, static_cast<uint32_t>(slots_));
  store(w, kRegBoardStride, kBoardStride);
  for (int n = 0; n < slots_; ++n) {
    if (!boards_[n].present) continue;
    const uint32_t base = board_offset(n);
    for (uint32_t offset = 0; offset < kBoardStride; offset += 4) store(w, base + offset, 0);
    for (int s = 0; s < kAxesPerBoard; ++s) store(w, base + current_command_register(s), kCurrentZero);
  }
  publish();
  store_release(w, kRegMapId, kMapId);
  return true;
}

FpgaEmulator::~FpgaEmulator() {
  stop();
  if (window_.base) {
    for (uint32_t offset = 0; offset < window_.mapped_bytes; offset += 4) store(window_.base, offset, kAllOnes);
    if (setup_.unlink_on_close) unlink(setup_.boards.fpga.device);
  }
  close_window(&window_);
  delete sim_;
}

// ---------------------------------------------------------------------------------------------
// The boards.

bool FpgaEmulator::fault_active(FpgaFaultKind kind, int board, int slot, int64_t t, const FpgaFaultSpec** spec) const {
  if (fault_count_ == 0) return false;
  for (const Fault& f : faults_) {
    if (!f.in_use || f.spec.kind != kind) continue;
    if (f.spec.board >= 0 && f.spec.board != board) continue;
    if (f.spec.slot >= 0 && slot >= 0 && f.spec.slot != slot) continue;
    if (t < f.spec.start_ns || (f.spec.duration_ns > 0 && t >= f.spec.start_ns + f.spec.duration_ns)) continue;
    if (spec) *spec = &f.spec;
    return true;
  }
  return false;
}

bool FpgaEmulator::kicked(int board) const {
  return load_acquire(window_.base, board_offset(board) + kRegWatchdogKick) != boards_[board].kick_seen;
}

void FpgaEmulator::update_outputs(Board& b) {
  const bool requested = (b.control & kControlPowerRequest) != 0;
  b.power_good = requested && !b.power_fault;
  for (int s = 0; s < kAxesPerBoard; ++s) {
    b.amp_enabled[s] = b.power_good && !b.watchdog_expired && !b.amp_fault[s] && !b.relay_open &&
                       (b.control & 1u << (kControlAmpEnableShift + s)) != 0;
  }
}

void FpgaEmulator::commit(int n) {
  Board& b = boards_[n];
  const volatile uint8_t* w = window_.base;
  const uint32_t base = board_offset(n);
  b.kick_seen = load_acquire(w, base + kRegWatchdogKick);
  for (int s = 0; s < kAxesPerBoard; ++s) b.dac[s] = static_cast<uint16_t>(load(w, base + current_command_register(s)));
  b.control = load(w, base + kRegControl);
  b.watchdog_period_us = load(w, base + kRegWatchdogPeriod);
  b.watchdog_armed = b.watchdog_period_us > 0;
  const int64_t t = now_ns();
  b.last_kick_ns = t;
  if (b.control & kControlClearFaults) {
    b.watchdog_expired = false;
    if (!fault_active(FpgaFaultKind::kPowerLoss, n, -1, t)) b.power_fault = false;
    for (int s = 0; s < kAxesPerBoard; ++s) {
      if (!fault_active(FpgaFaultKind::kAmplifierFault, n, s, t)) b.amp_fault[s] = false;
    }
  }
  enforce(n, t);
}

void FpgaEmulator::enforce(int n, int64_t t) {
  Board& b = boards_[n];
  if (b.watchdog_armed && t - b.last_kick_ns > static_cast<int64_t>(b.watchdog_period_us) * 1000) {
    b.watchdog_expired = true;
  }
  if (fault_active(FpgaFaultKind::kPowerLoss, n, -1, t) && (b.control & kControlPowerRequest)) b.power_fault = true;
  b.relay_open = fault_active(FpgaFaultKind::kSafetyRelayOpen, n, -1, t);
  for (int s = 0; s < kAxesPerBoard; ++s) {
    if (fault_active(FpgaFaultKind::kAmplifierFault, n, s, t)) b.amp_fault[s] = true;
  }
  update_outputs(b);
}

void FpgaEmulator::drive_arms() {
  hal_output_frame frame;
  std::memset(&frame, 0, sizeof frame);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!arms_.present[a]) continue;
    const ArmMap& m = arms_.map[a];
    double torque_actuator[kArmAxes] = {}, effort[kArmAxes] = {};
    bool any = false;
    for (int i = 0; i < m.axes; ++i) {
      const Board& b = boards_[m.board_of(i)];
      const int s = ArmMap::slot_of(i);
      if (!b.amp_enabled[s] || !m.driven[i]) continue;
      torque_actuator[i] = m.torque_constant[i] * decode_current(b.dac[s], m.dac_cpa[i]);
      any = true;
    }
    joint_torque_from_actuator(m, torque_actuator, effort);
    hal_arm_output& out = frame.arm[a];
    out.mode = any ? HAL_MODE_EFFORT : HAL_MODE_DISABLED;
    out.amplifier_enable = any ? 1 : 0;
    for (int i = 0; i < m.axes; ++i) out.effort[i] = effort[i];
  }
  sim_->write(&frame);
}

void FpgaEmulator::step(int64_t dt_ns) {
  const int64_t t = now_ns();
  for (int n = 0; n < slots_; ++n) {
    if (boards_[n].present) enforce(n, t);
  }
  drive_arms();
  sim_->advance_to(t + dt_ns);
  now_.store(sim_->now_ns(), std::memory_order_release);
}

void FpgaEmulator::publish() {
  const int64_t t = now_ns();
  hal_input_frame frame;
  sim_->read(&frame);

  // Actuator-space state of every arm: positions, velocities, motor currents.
  double position[HAL_ARM_COUNT][kArmAxes] = {}, velocity[HAL_ARM_COUNT][kArmAxes] = {};
  double current[HAL_ARM_COUNT][kArmAxes] = {};
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!arms_.present[a]) continue;
    const ArmMap& m = arms_.map[a];
    double torque[kArmAxes];
    actuator_from_joint(m, frame.arm[a].position, position[a]);
    actuator_from_joint(m, frame.arm[a].velocity, velocity[a]);
    actuator_torque_from_joint(m, frame.arm[a].effort, torque);
    for (int i = 0; i < m.axes; ++i) current[a][i] = m.driven[i] ? torque[i] / m.torque_constant[i] : 0.0;
  }

  volatile uint8_t* w = window_.base;
  const uint32_t seq = sequence_;
  store(w, kRegSnapshotSeq, seq + 1);
  fence_release();
  for (int n = 0; n < slots_; ++n) {
    const Board& b = boards_[n];
    if (!b.present || fault_active(FpgaFaultKind::kStopUpdating, n, -1, t)) continue;
    const uint32_t base = board_offset(n);
    uint32_t status = b.relay_open ? 0u : kStatusSafetyRelay;
    if (b.power_good) status |= kStatusPowerGood;
    if (b.power_fault) status |= kStatusPowerFault;
    if (b.watchdog_expired) status |= kStatusWatchdogExpired;
    uint32_t din = 0;
    for (int s = 0; s < kAxesPerBoard; ++s) {
      if (b.amp_enabled[s]) status |= 1u << (kStatusAmpEnabledShift + s);
      if (b.amp_fault[s]) status |= 1u << (kStatusAmpFaultShift + s);
    }
    if (b.arm >= 0) {
      const int a = b.arm;
      const ArmMap& m = arms_.map[a];
      const RobotModel& model = arms_.model[a];
      for (int s = 0; s < b.axes; ++s) {
        const int i = b.first_axis + s;
        const double q = frame.arm[a].position[i];
        if (model.position_min[i] < model.position_max[i]) {
          if (q < model.position_min[i]) din |= 1u << (kDinLimitNegShift + s);
          if (q > model.position_max[i]) din |= 1u << (kDinLimitPosShift + s);
        }
        uint32_t encoder = encode_encoder(position[a][i], m.encoder_cpu[i]);
        const FpgaFaultSpec* spec = nullptr;
        if (fault_active(FpgaFaultKind::kFlipEncoder, n, s, t, &spec)) encoder ^= 1u << (spec->bit & 31);
        double pot_position = position[a][i];
        if (fault_active(FpgaFaultKind::kPotDisagreement, n, s, t, &spec)) pot_position += spec->offset;
        uint32_t current_reg = encode_current(current[a][i], m.dac_cpa[i]);
        if (fault_active(FpgaFaultKind::kCurrentRunaway, n, s, t)) current_reg = 0xFFFFu;
        store(w, base + axis_register(s, kAxisEncoderPosition), encoder);
        store(w, base + axis_register(s, kAxisEncoderVelocity), encode_velocity(velocity[a][i], m.encoder_cpu[i]));
        store(w, base + axis_register(s, kAxisCurrentFeedback), current_reg);
        store(w, base + axis_register(s, kAxisPotentiometer), encode_pot(pot_position, m.pot_cpu[i], m.pot_offset[i]));
      }
      const int psm = a == HAL_ARM_PSM1 ? 0 : a == HAL_ARM_PSM2 ? 1 : -1;
      if (psm >= 0 && m.board[0] == n) {
        store(w, base + kRegAuxStatus, frame.trocar[psm].valid ? kAuxValid : 0u);
        store(w, base + kRegAux0, encode_aux_force(frame.trocar[psm].force[0]));
        store(w, base + kRegAux1, encode_aux_force(frame.trocar[psm].force[1]));
      }
    }
    if (n == console_board_) {
      const hal_console& c = frame.console;
      if (c.clutch) din |= kDinClutch;
      if (c.camera) din |= kDinCamera;
      if (c.camera_minus) din |= kDinCameraMinus;
      if (c.camera_plus) din |= kDinCameraPlus;
      if (c.bicoag) din |= kDinBicoag;
      if (c.coag) din |= kDinCoag;
      if (c.operator_present) din |= kDinHeadSensor;
    }
    store(w, base + kRegBoardId, board_id_word(n));
    store(w, base + kRegFirmware, setup_.firmware);
    store(w, base + kRegStatus, status);
    store(w, base + kRegDigitalIn, din);
    store(w, base + kRegTimeLo, static_cast<uint32_t>(static_cast<uint64_t>(t)));
    store(w, base + kRegTimeHi, static_cast<uint32_t>(static_cast<uint64_t>(t) >> 32));
    store(w, base + kRegWatchdogStatus, (b.watchdog_expired ? kWatchdogExpired : 0u) |
                                            (b.watchdog_armed ? kWatchdogArmed : 0u) |
                                            (b.kick_seen & 0xFFFFu) << kWatchdogLastKickShift);
  }
  store(w, kRegClockLo, static_cast<uint32_t>(static_cast<uint64_t>(t)));
  store(w, kRegClockHi, static_cast<uint32_t>(static_cast<uint64_t>(t) >> 32));
  sequence_ = seq + 2;
  store_release(w, kRegSnapshotSeq, sequence_);
}

// ---------------------------------------------------------------------------------------------
// Pacing.

bool FpgaEmulator::try_lockstep_cycle() {
  for (int n = 0; n < slots_; ++n) {
    if (boards_[n].present && !kicked(n)) return false;
  }
  std::lock_guard<std::mutex> guard(mutex_);
  for (int n = 0; n < slots_; ++n) {
    if (boards_[n].present) commit(n);
  }
  step(period_ns_);
  publish();
  cycles_.fetch_add(1, std::memory_order_acq_rel);
  return true;
}

void FpgaEmulator::advance(int64_t dt_ns) {
  std::lock_guard<std::mutex> guard(mutex_);
  const int64_t end = now_ns() + dt_ns;
  while (now_ns() < end) {
    for (int n = 0; n < slots_; ++n) {
      if (boards_[n].present && kicked(n)) commit(n);
    }
    const int64_t remaining = end - now_ns();
    step(remaining < update_ns_ ? remaining : update_ns_);
    publish();
    cycles_.fetch_add(1, std::memory_order_acq_rel);
  }
}

void FpgaEmulator::republish() {
  std::lock_guard<std::mutex> guard(mutex_);
  publish();
}

bool FpgaEmulator::start() {
  if (running_) return true;
  stop_.store(false, std::memory_order_release);
  thread_ = std::thread([this] { run_thread(); });
  running_ = true;
  return true;
}

void FpgaEmulator::stop() {
  if (!running_) return;
  stop_.store(true, std::memory_order_release);
  thread_.join();
  running_ = false;
}

void FpgaEmulator::run_thread() {
  if (setup_.lockstep) {
    // Spin while the controller is busy (it answers within microseconds), then yield, then
    // poll gently so an idle controller does not cost a core.
    int64_t idle_since = monotonic_now_ns();
    int spins = 0;
    while (!stop_.load(std::memory_order_acquire)) {
      if (try_lockstep_cycle()) {
        idle_since = monotonic_now_ns();
        spins = 0;
        continue;
      }
      if (++spins < 200) continue;
      if (monotonic_now_ns() - idle_since < 1000000) {
        sched_yield();
      } else {
        monotonic_sleep_ns(20000);
      }
    }
    return;
  }
  int64_t next = monotonic_now_ns() + update_ns_;
  while (!stop_.load(std::memory_order_acquire)) {
    monotonic_sleep_until_ns(next);
    {
      std::lock_guard<std::mutex> guard(mutex_);
      for (int n = 0; n < slots_; ++n) {
        if (boards_[n].present && kicked(n)) commit(n);
      }
      step(update_ns_);
      publish();
    }
    cycles_.fetch_add(1, std::memory_order_acq_rel);
    next += update_ns_;
    const int64_t now = monotonic_now_ns();
    if (now - next > 10 * update_ns_) next = now + update_ns_;  // fell far behind: re-phase, no burst
  }
}

// ---------------------------------------------------------------------------------------------
// Faults and state.

int FpgaEmulator::inject(const FpgaFaultSpec& spec, std::string* error) {
  std::lock_guard<std::mutex> guard(mutex_);
  if (static_cast<int>(spec.kind) >= static_cast<int>(FpgaFaultKind::kCount)) {
    *error = "unknown fault kind";
    return -1;
  }
  const char* name = fpga_fault_name(spec.kind);
  if (spec.board < 0 ? !board_wide(spec.kind) : (spec.board >= slots_ || !boards_[spec.board].present)) {
    *error = std::string(name) + ": board " + std::to_string(spec.board) + " is not emulated";
    return -1;
  }
  if (!board_wide(spec.kind) && (spec.slot < 0 || spec.slot >= boards_[spec.board].axes)) {
    *error = std::string(name) + ": board " + std::to_string(spec.board) + " has no axis at slot " +
             std::to_string(spec.slot);
    return -1;
  }
  for (int id = 0; id < kFaultCapacity; ++id) {
    if (faults_[id].in_use) continue;
    faults_[id].spec = spec;
    faults_[id].in_use = true;
    ++fault_count_;
    return id;
  }
  *error = "fault table full";
  return -1;
}

void FpgaEmulator::clear_faults() {
  std::lock_guard<std::mutex> guard(mutex_);
  for (Fault& f : faults_) f.in_use = false;
  fault_count_ = 0;
}

bool FpgaEmulator::locate(int arm, int axis, int* board, int* slot) const {
  if (arm < 0 || arm >= HAL_ARM_COUNT || !arms_.present[arm] || axis < 0 || axis >= arms_.map[arm].axes) return false;
  *board = arms_.map[arm].board_of(axis);
  *slot = ArmMap::slot_of(axis);
  return true;
}

bool FpgaEmulator::amplifier_enabled(int board, int slot) const {
  std::lock_guard<std::mutex> guard(mutex_);
  return board >= 0 && board < slots_ && slot >= 0 && slot < kAxesPerBoard && boards_[board].amp_enabled[slot];
}

bool FpgaEmulator::any_amplifier_enabled(int arm) const {
  std::lock_guard<std::mutex> guard(mutex_);
  if (arm < 0 || arm >= HAL_ARM_COUNT || !arms_.present[arm]) return false;
  const ArmMap& m = arms_.map[arm];
  for (int i = 0; i < m.axes; ++i) {
    if (boards_[m.board_of(i)].amp_enabled[ArmMap::slot_of(i)]) return true;
  }
  return false;
}

bool FpgaEmulator::watchdog_expired(int board) const {
  std::lock_guard<std::mutex> guard(mutex_);
  return board >= 0 && board < slots_ && boards_[board].watchdog_expired;
}

bool FpgaEmulator::power_good(int board) const {
  std::lock_guard<std::mutex> guard(mutex_);
  return board >= 0 && board < slots_ && boards_[board].power_good;
}

}  // namespace suture::sim
