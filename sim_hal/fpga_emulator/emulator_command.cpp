#include "sim_hal/fpga_emulator/emulator_command.h"

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <string>

#include "sim_hal/emulator_config.h"
#include "hal/monotonic_clock.h"
#include "sim_hal/fpga_emulator/fpga_emulator.h"

namespace suture::sim {
namespace {

const char kUsage[] =
    "usage: suture fpga-emulator [--config FILE] [--lockstep] [--seconds S]\n"
    "  Plays the FPGA boards of the configuration (/hal/fpga) behind the register window\n"
    "  /hal/fpga/device, backed by the simulated arms (/arms, /sim, /world), until SIGINT or\n"
    "  SIGTERM (or S seconds). --lockstep runs one control period per complete command post (the\n"
    "  controller then needs /hal/fpga/clock \"board\"); otherwise the boards run in real time at\n"
    "  /hal/fpga/emulator/update_hz. Prints one line when the window is ready.\n";

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

}  // namespace

int fpga_emulator_command(int argc, char** argv, EmulatorConfigLoader load) {
  const char* config_path = "config/fpga.json";
  bool lockstep = false;
  double seconds = 0.0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--config") && i + 1 < argc) {
      config_path = argv[++i];
    } else if (!std::strcmp(argv[i], "--lockstep")) {
      lockstep = true;
    } else if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) {
      char* end = nullptr;
      seconds = std::strtod(argv[++i], &end);
      if (!end || *end || !(seconds > 0.0)) {
        std::fprintf(stderr, "suture fpga-emulator: --seconds %s: expected a positive number\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--help")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else {
      std::fprintf(stderr, "suture fpga-emulator: unknown argument '%s'\n%s", argv[i], kUsage);
      return 2;
    }
  }
  static EmulatorConfig config;
  ConfigErrors errors;
  if (!load(config_path, &config, &errors)) {
    errors.print(stderr);
    return 1;
  }
  FpgaEmulatorSetup setup = fpga_emulator_setup_from(config, config.sim, config.hal.fpga);
  if (lockstep) setup.lockstep = true;
  setup.unlink_on_close = true;
  std::string error;
  std::unique_ptr<FpgaEmulator> emulator(FpgaEmulator::create(setup, &error));
  if (!emulator) {
    std::fprintf(stderr, "suture fpga-emulator: %s\n", error.c_str());
    return 1;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  emulator->start();
  int boards = 0;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) boards += emulator->arms().present[a] ? emulator->arms().map[a].board_count : 0;
  std::printf("suture fpga-emulator: %s ready: %d boards, %s\n", emulator->window_path(), boards,
              setup.lockstep ? "lockstep (one control period per post)" : "real time");
  std::fflush(stdout);
  const double start_s = monotonic_now_s();
  while (!g_stop) {
    monotonic_sleep_ns(20000000);
    if (seconds > 0.0 && monotonic_now_s() - start_s >= seconds) break;
  }
  emulator->stop();
  std::printf("suture fpga-emulator: stopped at %.3f s of emulated time, %llu cycles\n", emulator->now_ns() * 1e-9,
              static_cast<unsigned long long>(emulator->cycles()));
  return 0;
}

}  // namespace suture::sim
