// The run's choice of HAL backend and each backend's own section of the file: /hal/backend picks
// a row of app/backends.cpp, /hal/fpga and /hal/socketcan configure those backends (their structs
// and rows live in their folders; the simulator's section is /sim, RunConfig::sim).
#pragma once

#include <cstdint>

#include "hal/fpga/fpga_config.h"
#include "hal/socketcan/socketcan_config.h"

namespace suture {

// The backends in the order of app/backends.cpp's rows (a static_assert there keeps them equal);
// the value is the row's index, the /hal/backend spelling is the row's name.
enum class HalBackend : int32_t { kSim = 0, kSocketCan = 1, kFpga = 2 };
constexpr int kHalBackendCount = 3;

struct HalConfig {
  HalBackend backend = HalBackend::kSim;  // /hal/backend
  FpgaConfig fpga;                        // /hal/fpga (hal/fpga/fpga_config.h)
  SocketCanConfig socketcan;              // /hal/socketcan (hal/socketcan/socketcan_config.h)
};

// "sim", "socketcan", "fpga": the row's name, as the file spells it; "?" out of range.
const char* hal_backend_name(HalBackend backend);

}  // namespace suture
