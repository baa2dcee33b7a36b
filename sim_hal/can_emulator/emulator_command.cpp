#include "sim_hal/can_emulator/emulator_command.h"

#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "hal/monotonic_clock.h"
#include "hal/socketcan/can_port.h"
#include "sim_hal/can_emulator/drive_emulator.h"
#include "sim_hal/can_emulator/hil_scenarios.h"

namespace suture::sim {
namespace {

const char kUsage[] =
    "usage: suture can-emulator --config FILE [--scenario NAME] [--fault SPEC]... [--log FILE]\n"
    "                           [--idle-exit-ms MS] [--ready-file FILE]\n"
    "  Plays the CiA 402 drives, the console IO node and the trocar force sensors of the\n"
    "  configuration's /hal/socketcan nodes on its CAN interfaces, backed by the simulated arms\n"
    "  and world (/sim/...). SYNC steps the simulation by one control period.\n"
    "  --scenario   telemanipulation | stitch: set-up and scripted operator (hil_scenarios.h)\n"
    "  --fault      KIND:TARGET@SYNC[+DURATION][=DELAY_US], kinds stop_heartbeat, emcy, disable,\n"
    "               preop, drop, corrupt, delay, bus_off, error_passive; e.g. emcy:PSM1.2@400\n"
    "  --log        per simulated period: SYNC count, time, whether every arm was unpowered, the\n"
    "               true PSM1, PSM2 and MTMR joints (CSV)\n"
    "  --idle-exit-ms  exit once the controller has been silent this long (default 1000)\n"
    "  --ready-file    created once the sockets are bound (a script waits for it)\n";

volatile bool g_stop = false;

void log_step(void* context, const DriveEmulator& emulator) {
  FILE* log = static_cast<FILE*>(context);
  const hal_output_frame& applied = emulator.applied();
  bool unpowered = true;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) unpowered = unpowered && applied.arm[a].mode == HAL_MODE_DISABLED;
  const SimBackend& sim = const_cast<DriveEmulator&>(emulator).sim();
  std::fprintf(log, "%llu,%.6f,%d", static_cast<unsigned long long>(emulator.syncs()), sim.now_ns() * 1e-9,
               emulator.syncs() > 1 && unpowered ? 1 : 0);
  for (int a : {HAL_ARM_PSM1, HAL_ARM_PSM2}) {
    for (int i = 0; i < 7; ++i) std::fprintf(log, ",%.9g", sim.arm(a).position()[i]);
  }
  for (int i = 0; i < 8; ++i) std::fprintf(log, ",%.9g", sim.arm(HAL_ARM_MTMR).position()[i]);
  std::fprintf(log, "\n");
}
void on_signal(int) { g_stop = true; }

}  // namespace

int can_emulator_command(int argc, char** argv, EmulatorConfigLoader load) {
  const char* config_path = nullptr;
  const char* scenario_name = nullptr;
  const char* log_path = nullptr;
  const char* ready_path = nullptr;
  std::vector<const char*> faults;
  long idle_ms = 1000;
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--config") && has_value) config_path = argv[++i];
    else if (!std::strcmp(argv[i], "--scenario") && has_value) scenario_name = argv[++i];
    else if (!std::strcmp(argv[i], "--fault") && has_value) faults.push_back(argv[++i]);
    else if (!std::strcmp(argv[i], "--log") && has_value) log_path = argv[++i];
    else if (!std::strcmp(argv[i], "--ready-file") && has_value) ready_path = argv[++i];
    else if (!std::strcmp(argv[i], "--idle-exit-ms") && has_value) idle_ms = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--help")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else {
      std::fprintf(stderr, "suture can-emulator: unknown argument '%s'\n%s", argv[i], kUsage);
      return 2;
    }
  }
  if (!config_path) {
    std::fprintf(stderr, "suture can-emulator: --config is required\n%s", kUsage);
    return 2;
  }
  static EmulatorConfig config;
  ConfigErrors errors;
  if (!load(config_path, &config, &errors)) {
    errors.print(stderr);
    return 1;
  }
  static can::CanBackendConfig can_config;
  std::string error;
  if (!can::can_backend_config_from(config, config.hal.socketcan, &can_config, &error)) {
    std::fprintf(stderr, "suture can-emulator: %s\n", error.c_str());
    return 1;
  }
  SimBackendConfig sim_config = sim_backend_config_from(config, config.sim);
  sim_config.with_world = config.sim.world;
  sim_config.realtime = false;  // SYNC is the clock
  hal_error hal_err{};
  SimBackend* sim = SimBackend::create(sim_config, &hal_err);
  if (!sim) {
    std::fprintf(stderr, "suture can-emulator: %s\n", hal_err.message);
    return 1;
  }
  HilScenario scenario = HilScenario::kTelemanipulation;
  if (scenario_name && !hil_scenario_from_name(scenario_name, &scenario)) {
    std::fprintf(stderr, "suture can-emulator: unknown scenario '%s' (telemanipulation, stitch)\n", scenario_name);
    delete sim;
    return 2;
  }
  if (scenario_name && !hil_scenario_prepare(scenario, config, *sim, &error)) {
    std::fprintf(stderr, "suture can-emulator: scenario %s: %s\n", scenario_name, error.c_str());
    delete sim;
    return 1;
  }
  static DriveEmulator emulator;
  if (!emulator.init(can_config, sim, nullptr, &error)) {
    std::fprintf(stderr, "suture can-emulator: %s\n", error.c_str());
    delete sim;
    return 1;
  }
  for (const char* text : faults) {
    EmulatorFault fault;
    if (!parse_emulator_fault(text, can_config, &fault, &error) || !emulator.add_fault(fault, &error)) {
      std::fprintf(stderr, "suture can-emulator: %s\n", error.c_str());
      delete sim;
      return 2;
    }
  }
  int fds[can::kMaxBuses] = {-1, -1, -1, -1};
  for (int b = 0; b < can_config.bus_count; ++b) {
    fds[b] = can::open_raw_socket(can_config.bus_interface[b], can_config.frame_format == CanFrameFormat::kFd, &error);
    if (fds[b] < 0) {
      std::fprintf(stderr, "suture can-emulator: %s\n", error.c_str());
      delete sim;
      return 1;
    }
  }
  FILE* log = nullptr;
  if (log_path) {
    log = std::fopen(log_path, "w");
    if (!log) {
      std::fprintf(stderr, "suture can-emulator: cannot write %s\n", log_path);
      delete sim;
      return 1;
    }
    std::fprintf(log, "sync,t_s,all_unpowered");
    for (const char* arm : {"PSM1", "PSM2"}) {
      for (int i = 0; i < 7; ++i) std::fprintf(log, ",%s_q%d", arm, i);
    }
    for (int i = 0; i < 8; ++i) std::fprintf(log, ",MTMR_q%d", i);
    std::fprintf(log, "\n");
    emulator.set_step_hook(log_step, log);
  }
  if (ready_path) {
    FILE* ready = std::fopen(ready_path, "w");
    if (ready) std::fclose(ready);
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  std::fprintf(stderr, "suture can-emulator: %d bus(es), %s, serving\n", can_config.bus_count,
               scenario_name ? scenario_name : "no scenario");
  int64_t last_frame = 0;
  bool started = false;
  const int64_t idle_ns = idle_ms * 1000000;
  while (!g_stop) {
    can::wait_readable(fds, can_config.bus_count, 2000000);
    const int handled = emulator.service(fds);
    const int64_t t = monotonic_now_ns();
    if (handled > 0) {
      last_frame = t;
      started = true;
    }
    if (started && idle_ns > 0 && t - last_frame > idle_ns) break;
  }
  if (log) std::fclose(log);
  for (int b = 0; b < can_config.bus_count; ++b) close(fds[b]);
  std::fprintf(stderr, "suture can-emulator: %llu SYNCs answered\n", static_cast<unsigned long long>(emulator.syncs()));
  delete sim;
  return 0;
}

}  // namespace suture::sim
