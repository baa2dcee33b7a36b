// `suture fpga-emulator`: the FPGA emulator as a process of its own, owning the register window
// a controller with /hal/backend "fpga" maps.
#pragma once

#include "sim_hal/emulator_config.h"

namespace suture::sim {

// `load` reads the --config file (the program's loader, app/config_file.h: sim_hal does no
// configuration file I/O of its own).
int fpga_emulator_command(int argc, char** argv, EmulatorConfigLoader load);

}  // namespace suture::sim
