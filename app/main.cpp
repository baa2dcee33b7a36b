// The `suture` program: one binary, one subcommand per job.
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "app/commands.h"
#include "app/config_file.h"
#include "app/install_paths.h"
#include "sim_hal/fpga_emulator/emulator_command.h"
#include "sim_hal/can_emulator/emulator_command.h"

// The version (VERSION) and the commit, given to this file only by deploy/install.mk: a new
// commit recompiles it and relinks the program, not every test that links the app library.
#ifndef SUTURE_VERSION
#define SUTURE_VERSION "unknown"
#endif
#ifndef SUTURE_COMMIT
#define SUTURE_COMMIT "unknown"
#endif

namespace {

// The emulators (sim_hal/) read the core's part of the run's file (and validate all of it).
bool load_emulator_config(const char* path, suture::Config* out, suture::ConfigErrors* errors) {
  static suture::RunConfig run;
  if (!suture::load_config(path, &run, errors)) return false;
  if (out) *out = run;
  return true;
}

// The emulator (sim_hal/, which may not know app/'s install paths) defaults to config/fpga.json
// of the current directory; an installed copy hands it its own etc/suture/fpga.json instead.
int fpga_emulator_main(int argc, char** argv) {
  bool has_config = false;
  for (int i = 1; i < argc; ++i) has_config = has_config || !std::strcmp(argv[i], "--config");
  if (has_config || !suture::app::install_paths().installed) {
    return suture::sim::fpga_emulator_command(argc, argv, load_emulator_config);
  }
  static std::string installed = suture::app::default_config_file("fpga.json");
  static std::vector<char*> args;
  args.assign(argv, argv + argc);
  static char config_flag[] = "--config";
  args.push_back(config_flag);
  args.push_back(installed.data());
  args.push_back(nullptr);
  return suture::sim::fpga_emulator_command(argc + 2, args.data(), load_emulator_config);
}
int can_emulator_main(int argc, char** argv) { return suture::sim::can_emulator_command(argc, argv, load_emulator_config); }

struct Subcommand {
  const char* name;
  int (*run)(int argc, char** argv);
  const char* summary;
};

constexpr Subcommand kSubcommands[] = {
    {"model", suture::app::model_command, "inspect a URDF: info, fk, jacobian, rnea, crba"},
    {"demo", suture::app::demo_command, "a short simulated run of the arms from a configuration"},
    {"fsm", suture::app::fsm_command, "print the password state machine's table"},
    {"study", suture::app::study_command, "the simulated user study of the four paradigms (make run)"},
    {"run", suture::app::run_command, "the controller, both sides in one process, published on LCM"},
    {"master", suture::app::master_command, "the master side of a split run (MTMs), over LCM"},
    {"slave", suture::app::slave_command, "the slave side of a split run (PSMs and the assist), over LCM"},
    {"replay", suture::app::replay_command, "play an LCM log back onto the bus"},
    {"world", suture::app::world_command, "probe the simulated needle-tissue model along a prescribed motion"},
    {"identify", suture::app::identify_command, "excite the simulated arms; fit joint friction from a log"},
    {"keygen", suture::app::keygen_command, "make or rotate the key file of the authenticated channels"},
    {"fpga-emulator", fpga_emulator_main, "play the FPGA boards behind a register window"},
    {"can-emulator", can_emulator_main, "play the CAN drives and sensors on vcan (HIL)"},
    {"config", suture::app::config_command, "check a configuration (and its URDFs); show the install paths"},
    {"rt-check", suture::app::rt_check_command, "this box's loop wake-up latency against cyclictest's"},
    {"view", suture::app::view_command, "the run in the browser and as a Foxglove WebSocket server (docs/view.md)"},
    {"export", suture::app::export_command, "convert an LCM log: --mcap for Foxglove (docs/view.md)"},
};

void usage(std::FILE* out) {
  std::fprintf(out, "usage: suture <command> [options]\n\ncommands:\n");
  for (const Subcommand& c : kSubcommands) std::fprintf(out, "  %-14s %s\n", c.name, c.summary);
  std::fprintf(out, "\n'suture <command> --help' describes each command; 'suture --version' the build.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  if (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help")) {
    usage(stdout);
    return 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    std::printf("suture %s (commit %s)\n", SUTURE_VERSION, SUTURE_COMMIT);
    return 0;
  }
  for (const Subcommand& c : kSubcommands) {
    if (!std::strcmp(argv[1], c.name)) return c.run(argc - 1, argv + 1);
  }
  std::fprintf(stderr, "suture: unknown command '%s'\n", argv[1]);
  usage(stderr);
  return 2;
}
