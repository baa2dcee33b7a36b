// `suture can-emulator`: the drive emulator as a program (sim_hal/can_emulator/drive_emulator.h)
// on the configuration's CAN interfaces.
#pragma once

#include "sim_hal/emulator_config.h"

namespace suture::sim {

// `load` reads the --config file (the program's loader, app/config_file.h: sim_hal does no
// configuration file I/O of its own).
int can_emulator_command(int argc, char** argv, EmulatorConfigLoader load);

}  // namespace suture::sim
