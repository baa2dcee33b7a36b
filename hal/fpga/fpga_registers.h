// The FPGA register window: offsets, bit fields and encodings (docs/fpga.md is the same map as a
// table, one row a register). Shared by the backend (hal/fpga/fpga_backend.*) and the emulator
// (sim_hal/fpga_emulator/), so the two sides cannot disagree about a register.
//
// Every register is 32 bits wide, little-endian, naturally aligned. The window is a bridge
// header at offset 0 followed by one 256-byte slot per board number (slot b at
// kBoardBase + b * kBoardStride); a slot nobody answers at reads all ones, as an absent device
// does on PCIe.
//
// Consistency: the read side of every slot plus the bridge clock form one snapshot, published
// under the sequence counter kSnapshotSeq (a seqlock): the boards make it odd, update, make it
// even. A reader takes it (even), copies what it needs, and takes it again; equal means the copy
// is one snapshot. Writes are posted board by board (current commands, then the control word),
// then the watchdog kicks in board order: a kick (a WATCHDOG_KICK value different from the
// previous one) commits that board's posted commands and restarts its watchdog.
#pragma once

#include <cstdint>

namespace suture::fpga {

// ---- Identity --------------------------------------------------------------------------------
constexpr uint32_t kMapId = 0x46504741u;        // "FPGA" read as a big-endian word
constexpr uint32_t kMapVersion = 0x00010000u;   // 1.0
constexpr uint32_t kBoardIdSignature = 0x514C4100u;  // "QLA" in the upper 24 bits, board number below
constexpr uint32_t kBoardIdSignatureMask = 0xFFFFFF00u;
constexpr uint32_t kFirmwareMajor = 1;          // the map this code implements
constexpr uint32_t kAllOnes = 0xFFFFFFFFu;

constexpr uint32_t firmware_word(uint32_t major, uint32_t minor) { return major << 16 | (minor & 0xFFFFu); }
constexpr uint32_t firmware_major(uint32_t word) { return word >> 16; }
constexpr uint32_t firmware_minor(uint32_t word) { return word & 0xFFFFu; }
constexpr uint32_t board_id_word(int board) { return kBoardIdSignature | (static_cast<uint32_t>(board) & 0xFFu); }

// ---- Layout ----------------------------------------------------------------------------------
constexpr int kAxesPerBoard = 4;
constexpr int kMaxBoards = 16;
constexpr uint32_t kBoardBase = 0x100;
constexpr uint32_t kBoardStride = 0x100;
constexpr uint32_t board_offset(int board) { return kBoardBase + kBoardStride * static_cast<uint32_t>(board); }
// Bytes a window needs for boards 0 .. last_board.
constexpr uint32_t window_bytes(int last_board) { return board_offset(last_board + 1); }

// Bridge header.
constexpr uint32_t kRegMapId = 0x000;        // R  kMapId
constexpr uint32_t kRegMapVersion = 0x004;   // R  kMapVersion
constexpr uint32_t kRegBoardSlots = 0x008;   // R  slots in the window
constexpr uint32_t kRegBoardStride = 0x00C;  // R  kBoardStride
constexpr uint32_t kRegSnapshotSeq = 0x010;  // R  seqlock: odd while the boards update
constexpr uint32_t kRegClockLo = 0x018;      // R  bridge clock, ns, low word (snapshot)
constexpr uint32_t kRegClockHi = 0x01C;      // R  high word

// Board slot, read side (snapshot).
constexpr uint32_t kRegBoardId = 0x00;         // R  board_id_word(b)
constexpr uint32_t kRegFirmware = 0x04;        // R  firmware_word(major, minor)
constexpr uint32_t kRegStatus = 0x08;          // R  kStatus* bits
constexpr uint32_t kRegDigitalIn = 0x0C;       // R  kDin* bits
constexpr uint32_t kRegTimeLo = 0x10;          // R  ns of this board's latest sample, low word
constexpr uint32_t kRegTimeHi = 0x14;          // R  high word
constexpr uint32_t kRegWatchdogStatus = 0x18;  // R  kWatchdog* bits, last kick in [31:16]
constexpr uint32_t kRegAuxStatus = 0x1C;       // R  kAuxValid
constexpr uint32_t kRegAxisBase = 0x20;        // per axis i: kRegAxisBase + kAxisStride * i
constexpr uint32_t kAxisStride = 0x10;
constexpr uint32_t kAxisEncoderPosition = 0x0;  // R  int32 counts
constexpr uint32_t kAxisEncoderVelocity = 0x4;  // R  int32, 1/256 count per second
constexpr uint32_t kAxisCurrentFeedback = 0x8;  // R  [15:0] offset binary, 0x8000 = 0 A
constexpr uint32_t kAxisPotentiometer = 0xC;    // R  [15:0] ADC counts
constexpr uint32_t kRegAux0 = 0x60;            // R  int32, 1e-5 N: trocar force x (a PSM's first board)
constexpr uint32_t kRegAux1 = 0x64;            // R  int32, 1e-5 N: trocar force y
// Board slot, write side (committed by the kick).
constexpr uint32_t kRegCurrentCommand = 0x80;  // W  per axis i at +4 i: [15:0] offset binary
constexpr uint32_t kRegControl = 0x90;         // W  kControl* bits
constexpr uint32_t kRegWatchdogPeriod = 0x94;  // W  us; 0 = watchdog off
constexpr uint32_t kRegWatchdogKick = 0x98;    // W  a value different from the previous one

constexpr uint32_t axis_register(int axis, uint32_t field) {
  return kRegAxisBase + kAxisStride * static_cast<uint32_t>(axis) + field;
}
constexpr uint32_t current_command_register(int axis) { return kRegCurrentCommand + 4u * static_cast<uint32_t>(axis); }

// STATUS.
constexpr uint32_t kStatusPowerGood = 1u << 0;       // motor supply on
constexpr uint32_t kStatusPowerFault = 1u << 1;      // supply lost while requested (latched)
constexpr uint32_t kStatusWatchdogExpired = 1u << 2; // latched; amplifiers are off
constexpr uint32_t kStatusSafetyRelay = 1u << 3;     // emergency-stop chain closed
constexpr int kStatusAmpEnabledShift = 8;            // [11:8] amplifier i on
constexpr int kStatusAmpFaultShift = 12;             // [15:12] amplifier i fault (latched)

// DIGITAL_IN (1 = active).
constexpr int kDinHomeShift = 0;        // [3:0]
constexpr int kDinLimitNegShift = 4;    // [7:4]
constexpr int kDinLimitPosShift = 8;    // [11:8]
constexpr uint32_t kDinClutch = 1u << 16;
constexpr uint32_t kDinCamera = 1u << 17;
constexpr uint32_t kDinCameraMinus = 1u << 18;
constexpr uint32_t kDinCameraPlus = 1u << 19;
constexpr uint32_t kDinBicoag = 1u << 20;
constexpr uint32_t kDinCoag = 1u << 21;
constexpr uint32_t kDinHeadSensor = 1u << 22;

// WATCHDOG_STATUS.
constexpr uint32_t kWatchdogExpired = 1u << 0;
constexpr uint32_t kWatchdogArmed = 1u << 1;  // period set and at least one kick seen
constexpr int kWatchdogLastKickShift = 16;

// AUX_STATUS.
constexpr uint32_t kAuxValid = 1u << 0;

// CONTROL.
constexpr uint32_t kControlPowerRequest = 1u << 0;
constexpr int kControlAmpEnableShift = 8;  // [11:8] amplifier i requested on
constexpr uint32_t kControlClearFaults = 1u << 16;  // at the commit: clear latched faults whose cause is gone

// ---- Encodings -------------------------------------------------------------------------------
constexpr uint32_t kCurrentZero = 0x8000u;
constexpr double kVelocityScale = 256.0;   // register counts per (encoder count per second)
constexpr double kAuxNewtonsPerCount = 1e-5;

// ---- Access ------------------------------------------------------------------------------------
// Register accesses are single aligned 32-bit loads and stores (never merged or torn, which a
// device register needs); the seqlock's ordering comes from the fences below.
inline uint32_t load(const volatile uint8_t* window, uint32_t offset) {
  return __atomic_load_n(reinterpret_cast<const volatile uint32_t*>(window + offset), __ATOMIC_RELAXED);
}
inline void store(volatile uint8_t* window, uint32_t offset, uint32_t value) {
  __atomic_store_n(reinterpret_cast<volatile uint32_t*>(window + offset), value, __ATOMIC_RELAXED);
}
inline uint32_t load_acquire(const volatile uint8_t* window, uint32_t offset) {
  return __atomic_load_n(reinterpret_cast<const volatile uint32_t*>(window + offset), __ATOMIC_ACQUIRE);
}
inline void store_release(volatile uint8_t* window, uint32_t offset, uint32_t value) {
  __atomic_store_n(reinterpret_cast<volatile uint32_t*>(window + offset), value, __ATOMIC_RELEASE);
}
inline void fence_acquire() { __atomic_thread_fence(__ATOMIC_ACQUIRE); }
inline void fence_release() { __atomic_thread_fence(__ATOMIC_RELEASE); }

inline int64_t join_time(uint32_t lo, uint32_t hi) {
  return static_cast<int64_t>(static_cast<uint64_t>(hi) << 32 | lo);
}

}  // namespace suture::fpga
