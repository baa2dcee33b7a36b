// `suture master`: the console side of a split run (app/master_side.h): the MTMs on this
// process's HAL, their state out on LCM, the assist's impedance reference in.
#include <cstdio>
#include <string>

#include "app/backends.h"
#include "app/run_config.h"
#include "app/commands.h"
#include "app/lcm_process.h"
#include "app/master_side.h"
#include "app/realtime.h"
#include "core/assist/assist_config.h"
#include "core/loop/control_loop.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture master [--config FILE] [--lcm-url URL] [--duration S] [--script FILE] [--log PATH]\n"
    "  The master side of a split run: MTMR, MTML and the console on this process's HAL. Publishes\n"
    "  MTMR/state and MTML/state every tick; applies the impedance reference of MTMR/servo_cf and\n"
    "  MTML/servo_cf from `suture slave`. A command older than /lcm/master_command_max_age_s is lost:\n"
    "  that master's amplifiers go off and a fault goes out on master/faults. --script drives the\n"
    "  simulated operator (app/operator_script.h). A simulated HAL runs at wall-clock pace. Stops\n"
    "  after --duration seconds, or on SIGINT/SIGTERM. See docs/lcm.md.\n";

}  // namespace

int master_command(int argc, char** argv) {
  ProcessOptions options;
  const int parsed = parse_process_options("master", kUsage, argc, argv, &options);
  if (parsed >= 0) return parsed;
  static RunConfig config;
  if (!load_process_config("master", options, &config)) return 1;
  config.sim.realtime = true;  // two processes meet on the wall clock
  config.sim.world = false;    // the world is the slave side's
  config.arms[HAL_ARM_PSM1].present = config.arms[HAL_ARM_PSM2].present = false;
  static ArmSet arms;
  static AssistSettings assist;
  std::string error;
  if (!load_arm_set(config, &arms, &error) || !assist_settings_from(config, &assist, &error)) {
    std::fprintf(stderr, "suture master: %s\n", error.c_str());
    return 1;
  }
  static msgs::Bus bus;
  if (!open_process_bus("master", config, &bus)) return 1;
  OpenedBackend backend;
  if (!open_backend(config, &backend, &error)) {
    std::fprintf(stderr, "suture master: %s\n", error.c_str());
    return 1;
  }
  static msgs::Telemetry joints;
  static msgs::AssistTelemetry telemetry;
  msgs::AssistTelemetrySettings ts;
  ts.arms[HAL_ARM_PSM1] = ts.arms[HAL_ARM_PSM2] = false;
  ts.state_messages = false;  // the master side publishes its state itself, every tick
  ts.assist = false;
  ts.faults_channel = "master/faults";
  static MasterSide side;
  static OperatorScriptPlayer script_player;  // plays --script; a `repeat` cycle is fed from the tick
  MasterSideSettings ms;
  ms.dt = 1.0 / config.loop.rate_hz;
  ms.command_max_age_ns = static_cast<int64_t>(config.lcm.master_command_max_age_s * 1e9);
  ms.impedance = assist.impedance;
  ms.observer_gain = assist.observer_gain;
  ms.wrench_damping = assist.wrench_damping;
  ms.stiffness = assist.stiffness;
  ms.bounds = safety::bounds_settings_from(config.safety);
  ms.joint_limit_margin_rad = config.safety.joint_limit_margin_rad;
  static msgs::Keyring keyring;
  bool keys_ok = true;
  ms.keyring = load_process_keyring("master", config, &keyring, &keys_ok);
  if (!keys_ok) {
    close_backend(backend);
    return 1;
  }
  ms.auth_window_ns = static_cast<int64_t>(config.lcm.auth_window_s * 1e9);
  static msgs::BusThread receiver;
  static msgs::EventLogRecorder recorder;
  msgs::EventLogOptions log_options;
  log_options.dispatch = false;  // the receive thread dispatches the bus
  if (!open_process_telemetry(config, bus, "master/loop/stats", ts, &joints, &telemetry, &error) ||
      !master_side_init(side, &arms, ms, bus, &joints, &telemetry, &error) ||
      !load_script_on_sim(options, backend, arms, &error, &script_player) ||
      (!options.log_path.empty() && !recorder.open(bus.lcm(), options.log_path.c_str(), &error, log_options))) {
    std::fprintf(stderr, "suture master: %s\n", error.c_str());
    close_backend(backend);
    return 1;
  }
  receiver.start(bus);

  static ControlLoop loop;
  const LoopSettings ls = loop_settings_from(config);
  enter_realtime(config.loop.realtime, stderr);
  if (!loop.start(backend.handle, ls, script_player.wrap(master_side_callbacks(side)))) {
    std::fprintf(stderr, "suture master: the loop refused rate %.1f Hz\n", ls.rate_hz);
    close_backend(backend);
    return 1;
  }
  std::printf("suture master: %s on %s, %.0f Hz, command max age %.1f ms\n", options.config_path.c_str(),
              bus.url().c_str(), ls.rate_hz, ms.command_max_age_ns * 1e-6);
  std::fflush(stdout);
  loop.run(duration_ticks(options, config), install_stop_signals());

  receiver.stop();
  joints.stop_worker();
  telemetry.stop_worker();
  const LoopStatistics& s = loop.statistics();
  std::printf("suture master: %llu ticks, %llu overruns (%llu on the wall clock, worst tick %.0f us), "
              "%llu ticks without a fresh command, commands rejected %llu/%llu, telemetry dropped %llu\n",
              static_cast<unsigned long long>(s.ticks), static_cast<unsigned long long>(s.overruns),
              static_cast<unsigned long long>(s.wall_overruns), s.worst_tick_ns * 1e-3,
              static_cast<unsigned long long>(side.lost_ticks), static_cast<unsigned long long>(side.rejected[0].load()),
              static_cast<unsigned long long>(side.rejected[1].load()),
              static_cast<unsigned long long>(telemetry.dropped() + joints.dropped()));
  if (script_player.active()) {
    std::printf("suture master: operator script: %llu cycles scheduled, %llu refused (queue full)\n",
                static_cast<unsigned long long>(script_player.cycles_scheduled()),
                static_cast<unsigned long long>(script_player.cycles_refused()));
  }
  report_event_log("master", recorder);
  close_backend(backend);
  return 0;
}

}  // namespace suture::app
