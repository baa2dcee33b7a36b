// `suture fpga-emulator`: the FPGA emulator as a process of its own, owning the register window
// a controller with /hal/backend "fpga" maps.
#pragma once

namespace suture::sim {

int fpga_emulator_command(int argc, char** argv);

}  // namespace suture::sim
