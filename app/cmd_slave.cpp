// `suture slave`: the patient side of a split run (app/slave_side.h): the PSMs on this process's
// HAL and the assist, the masters' state from LCM.
#include <cstdio>
#include <string>

#include "app/backends.h"
#include "app/run_config.h"
#include "app/commands.h"
#include "app/lcm_process.h"
#include "app/realtime.h"
#include "app/slave_side.h"
#include "core/assist/assist_config.h"
#include "core/loop/control_loop.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture slave [--config FILE] [--lcm-url URL] [--duration S] [--log PATH]\n"
    "  The slave side of a split run: PSM1, PSM2 (and, simulated, the world) on this process's HAL\n"
    "  and the assist, fed with MTMR/state and MTML/state over LCM from `suture master`; sends\n"
    "  MTMR/servo_cf and MTML/servo_cf. Master state older than /lcm/master_state_max_age_s is\n"
    "  lost: the slaves hold, the assist faults, a fault goes out on slave/faults; it resumes when\n"
    "  fresh state returns and the operator resets (bicoag). A simulated HAL runs at wall-clock\n"
    "  pace. Stops after --duration seconds, or on SIGINT/SIGTERM. See docs/lcm.md.\n";

}  // namespace

int slave_command(int argc, char** argv) {
  ProcessOptions options;
  const int parsed = parse_process_options("slave", kUsage, argc, argv, &options);
  if (parsed >= 0) return parsed;
  static RunConfig config;
  if (!load_process_config("slave", options, &config)) return 1;
  config.sim.realtime = true;  // two processes meet on the wall clock
  static ArmSet arms;          // all four models: the assist reads the masters from their joints
  static AssistController assist;
  static AssistSettings settings;
  std::string error;
  if (!load_arm_set(config, &arms, &error) || !assist_settings_from(config, &settings, &error) ||
      !assist_init(assist, &arms, settings, 1.0 / config.loop.rate_hz, &error)) {
    std::fprintf(stderr, "suture slave: %s\n", error.c_str());
    return 1;
  }
  static RunConfig hal_config;
  hal_config = config;
  hal_config.arms[HAL_ARM_MTMR].present = hal_config.arms[HAL_ARM_MTML].present = false;
  static msgs::Bus bus;
  if (!open_process_bus("slave", config, &bus)) return 1;
  OpenedBackend backend;
  if (!open_backend(hal_config, &backend, &error)) {
    std::fprintf(stderr, "suture slave: %s\n", error.c_str());
    return 1;
  }
  static msgs::Telemetry joints;
  static msgs::AssistTelemetry telemetry;
  msgs::AssistTelemetrySettings ts;
  ts.arms[HAL_ARM_MTMR] = ts.arms[HAL_ARM_MTML] = false;
  ts.faults_channel = "slave/faults";
  static SlaveSide side;
  SlaveSideSettings ss;
  ss.master_max_age_ns = static_cast<int64_t>(config.lcm.master_state_max_age_s * 1e9);
  ss.bounds = safety::bounds_settings_from(config.safety);
  static msgs::Keyring keyring;
  bool keys_ok = true;
  ss.keyring = load_process_keyring("slave", config, &keyring, &keys_ok);
  if (!keys_ok) {
    close_backend(backend);
    return 1;
  }
  ss.auth_window_ns = static_cast<int64_t>(config.lcm.auth_window_s * 1e9);
  static msgs::BusThread receiver;
  static msgs::EventLogRecorder recorder;
  msgs::EventLogOptions log_options;
  log_options.dispatch = false;  // the receive thread dispatches the bus
  if (!open_process_telemetry(config, bus, "slave/loop/stats", ts, &joints, &telemetry, &error) ||
      !slave_side_init(side, &assist, ss, bus, &joints, &telemetry, &error) ||
      (!options.log_path.empty() && !recorder.open(bus.lcm(), options.log_path.c_str(), &error, log_options))) {
    std::fprintf(stderr, "suture slave: %s\n", error.c_str());
    close_backend(backend);
    return 1;
  }
  receiver.start(bus);

  static ControlLoop loop;
  const LoopSettings ls = loop_settings_from(config);
  enter_realtime(config.loop.realtime, stderr);
  if (!loop.start(backend.handle, ls, slave_side_callbacks(side))) {
    std::fprintf(stderr, "suture slave: the loop refused rate %.1f Hz\n", ls.rate_hz);
    close_backend(backend);
    return 1;
  }
  std::printf("suture slave: %s on %s, %.0f Hz, master state max age %.1f ms\n", options.config_path.c_str(),
              bus.url().c_str(), ls.rate_hz, ss.master_max_age_ns * 1e-6);
  std::fflush(stdout);
  loop.run(duration_ticks(options, config), install_stop_signals());

  receiver.stop();
  joints.stop_worker();
  telemetry.stop_worker();
  const LoopStatistics& s = loop.statistics();
  std::printf("suture slave: %llu ticks, %llu overruns (%llu on the wall clock, worst tick %.0f us), "
              "holds %llu (resumed %llu), master state rejected %llu/%llu, telemetry dropped %llu, assist %s\n",
              static_cast<unsigned long long>(s.ticks), static_cast<unsigned long long>(s.overruns),
              static_cast<unsigned long long>(s.wall_overruns), s.worst_tick_ns * 1e-3,
              static_cast<unsigned long long>(side.holds), static_cast<unsigned long long>(side.resumes),
              static_cast<unsigned long long>(side.rejected[0].load()),
              static_cast<unsigned long long>(side.rejected[1].load()),
              static_cast<unsigned long long>(telemetry.dropped() + joints.dropped()), fsm_state_name(assist.fsm.state));
  report_event_log("slave", recorder);
  close_backend(backend);
  return 0;
}

}  // namespace suture::app
