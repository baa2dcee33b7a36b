// What the emulators (fpga_emulator/, can_emulator/) read of the run's file: the core's part
// (the arms and the loop rate), the simulator's and the backend the emulator stands in for.
// The file is read by the program (app/, which knows every section and does the file I/O) and
// handed over through an EmulatorConfigLoader.
#pragma once

#include "core/config/config.h"
#include "hal/fpga/fpga_config.h"
#include "hal/socketcan/socketcan_config.h"
#include "sim_hal/sim_config.h"

namespace suture {

struct EmulatorConfig : Config {
  SimConfig sim;  // /sim
  struct {
    FpgaConfig fpga;            // /hal/fpga
    SocketCanConfig socketcan;  // /hal/socketcan
  } hal;
};

// Reads the run's file at `path` into *out; false with every error in *errors.
using EmulatorConfigLoader = bool (*)(const char* path, EmulatorConfig* out, ConfigErrors* errors);

}  // namespace suture
