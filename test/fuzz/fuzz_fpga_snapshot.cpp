// libFuzzer target: the FPGA backend's conversion of a register snapshot into an input frame
// (hal/fpga/fpga_backend.h: read() = the seqlock copy, the board checks, the actuator-to-joint
// conversion and the per-axis checks, the console and trocar fields), with the shipped
// configuration (config/default.json: the arms on boards 0-7, board clock as in lockstep).
//
// Input: 1 byte, the arm present (byte % 4: MTMR on boards 0-1, MTML 2-3, PSM1 4-5, PSM2 6-7;
// board 0 also carries the console), then one or more snapshots, each
//   1 byte   the command posted after the read: mode = byte % 6 (5: an unknown mode, refused),
//            amplifiers asked on when bit 7 is set
//   8 bytes  the bridge clock (CLOCK_LO, CLOCK_HI), little-endian
//   8 x 0x68 bytes  the read side of boards 0-7 (BOARD_ID .. AUX1), as the boards would write it
// A fresh backend opens on a fresh window for every input, so an input replays alone; one arm
// at a time because the open loads each arm's URDF (milliseconds), and no check of read()
// involves two arms. The seqlock stays even (a held-odd counter only makes read() wait out its
// timeout).
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "app/config_file.h"
#include "app/run_config.h"
#include "hal/fpga/fpga_backend.h"
#include "hal/fpga/fpga_registers.h"
#include "hal/fpga/fpga_window.h"

using namespace suture;
using namespace suture::fpga;

namespace {

constexpr int kBoards = 8;
constexpr uint32_t kReadSideBytes = kRegAux1 + 4;
constexpr size_t kSnapshotBytes = 1 + 8 + kBoards * kReadSideBytes;
constexpr int kMaxSnapshots = 8;

struct Rig {
  FpgaBackendConfig backend_config[HAL_ARM_COUNT];  // [a]: arm a alone
  Window window;
};

Rig& rig() {
  static Rig* r = [] {
    Rig* made = new Rig;
    RunConfig config;
    ConfigErrors errors;
    if (!load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors)) {
      errors.print(stderr);
      std::abort();
    }
    struct stat st;
    const std::string dir = stat("/dev/shm", &st) == 0 && S_ISDIR(st.st_mode) ? "/dev/shm" : "/tmp";
    const std::string path = dir + "/suture-fuzz-" + std::to_string(getpid()) + "-fpga";
    std::snprintf(config.hal.fpga.device, sizeof config.hal.fpga.device, "%s", path.c_str());
    config.hal.fpga.clock = FpgaClock::kBoard;
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      made->backend_config[a] = fpga_backend_config_from(config);
      for (int other = 0; other < HAL_ARM_COUNT; ++other) made->backend_config[a].arm_present[other] = other == a;
    }
    std::string error;
    if (!create_window(path.c_str(), window_bytes(kMaxBoards - 1), &made->window, &error)) {
      std::fprintf(stderr, "%s\n", error.c_str());
      std::abort();
    }
    std::atexit([] { unlink(rig().backend_config[0].fpga.device); });
    return made;
  }();
  return *r;
}

// The identity a present bridge and its boards show, everything else zero.
void reset_window(volatile uint8_t* w) {
  for (uint32_t offset = 0; offset < window_bytes(kMaxBoards - 1); offset += 4) store(w, offset, 0);
  store(w, kRegMapId, kMapId);
  store(w, kRegMapVersion, kMapVersion);
  store(w, kRegBoardSlots, kMaxBoards);
  store(w, kRegBoardStride, kBoardStride);
  for (int b = 0; b < kMaxBoards; ++b) {
    store(w, board_offset(b) + kRegBoardId, board_id_word(b));
    store(w, board_offset(b) + kRegFirmware, firmware_word(kFirmwareMajor, 0));
  }
}

uint32_t le32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
         static_cast<uint32_t>(p[3]) << 24;
}

volatile double sink;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  Rig& r = rig();
  const FpgaBackendConfig& backend_config = r.backend_config[data[0] % HAL_ARM_COUNT];
  ++data;
  --size;
  volatile uint8_t* w = r.window.base;
  reset_window(w);
  hal_backend* handle = nullptr;
  hal_error error{};
  if (fpga_hal_methods.open(&backend_config, &handle, &error) != 0) {
    std::fprintf(stderr, "fuzz_fpga_snapshot: %s\n", error.message);
    std::abort();
  }
  for (int n = 0; n < kMaxSnapshots && size >= kSnapshotBytes; ++n, data += kSnapshotBytes, size -= kSnapshotBytes) {
    store(w, kRegClockLo, le32(data + 1));
    store(w, kRegClockHi, le32(data + 5));
    for (int b = 0; b < kBoards; ++b) {
      const uint8_t* slot = data + 9 + b * kReadSideBytes;
      for (uint32_t offset = 0; offset < kReadSideBytes; offset += 4) store(w, board_offset(b) + offset, le32(slot + offset));
    }
    hal_input_frame in{};
    const int status = fpga_hal_methods.read(handle, &in);
    double sum = status;
    for (const hal_arm_input& arm : in.arm) {
      for (int i = 0; i < HAL_MAX_AXES; ++i) sum += arm.position[i] + arm.velocity[i] + arm.effort[i] + arm.axis_status[i];
    }
    sum += in.trocar[0].force[0] + in.trocar[1].force[1] + in.console.clutch;
    sink = sum;
    hal_fault_report report{};
    fpga_hal_methods.faults(handle, &report);
    if (std::memchr(report.last_message, '\0', sizeof report.last_message) == nullptr) __builtin_trap();

    hal_output_frame out{};
    out.sequence = in.sequence;
    for (hal_arm_output& arm : out.arm) {
      arm.mode = static_cast<hal_command_mode>(data[0] % 6);
      arm.amplifier_enable = (data[0] & 0x80) != 0;
      for (int i = 0; i < HAL_MAX_AXES; ++i) arm.position[i] = in.arm[&arm - out.arm].position[i];
    }
    fpga_hal_methods.write(handle, &out);
  }
  fpga_hal_methods.close(handle);
  return 0;
}
