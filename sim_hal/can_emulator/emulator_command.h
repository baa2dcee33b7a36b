// `suture can-emulator`: the drive emulator as a program (sim_hal/can_emulator/drive_emulator.h)
// on the configuration's CAN interfaces.
#pragma once

namespace suture::sim {

int can_emulator_command(int argc, char** argv);

}  // namespace suture::sim
