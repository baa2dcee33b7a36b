#include "app/config_file.h"
#include "app/run_config.h"
#include "app/lcm_process.h"

#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "app/operator_script.h"
#include "core/model/kinematics.h"
#include "sim_hal/sim_backend.h"

namespace suture::app {
namespace {

volatile bool g_stop = false;
void on_stop_signal(int) { g_stop = true; }

}  // namespace

int parse_process_options(const char* command, const char* usage, int argc, char** argv, ProcessOptions* o) {
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(a, "--help") || !std::strcmp(a, "-h")) {
      std::fputs(usage, stdout);
      return 0;
    } else if (!std::strcmp(a, "--config") && has_value) {
      o->config_path = argv[++i];
    } else if (!std::strcmp(a, "--lcm-url") && has_value) {
      o->lcm_url = argv[++i];
    } else if (!std::strcmp(a, "--log") && has_value) {
      o->log_path = argv[++i];
    } else if (!std::strcmp(a, "--script") && has_value) {
      o->script_path = argv[++i];
    } else if (!std::strcmp(a, "--duration") && has_value) {
      char* end = nullptr;
      o->duration_s = std::strtod(argv[++i], &end);
      if (!end || *end || !(o->duration_s > 0.0) || o->duration_s > 1e7) {
        std::fprintf(stderr, "suture %s: --duration: '%s' is not a positive number of seconds\n", command, argv[i]);
        return 2;
      }
    } else {
      std::fprintf(stderr, "suture %s: unknown argument '%s'\n%s", command, a, usage);
      return 2;
    }
  }
  return -1;
}

const volatile bool* install_stop_signals() {
  g_stop = false;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  return &g_stop;
}

bool load_process_config(const char* command, const ProcessOptions& options, RunConfig* config) {
  ConfigErrors errors;
  if (!load_config(options.config_path.c_str(), config, &errors)) {
    errors.print(stderr);
    return false;
  }
  if (!options.lcm_url.empty()) {
    if (options.lcm_url.size() >= sizeof config->lcm.url) {
      std::fprintf(stderr, "suture %s: --lcm-url: longer than %zu bytes\n", command, sizeof config->lcm.url - 1);
      return false;
    }
    std::snprintf(config->lcm.url, sizeof config->lcm.url, "%s", options.lcm_url.c_str());
  }
  return true;
}

bool open_process_bus(const char* command, const RunConfig& config, msgs::Bus* bus) {
  if (!std::strncmp(config.lcm.url, "udpm://", 7)) {
    const msgs::RouteCheck check = msgs::check_lcm_url(config.lcm.url, 500);
    if (!msgs::report_route_check(check, stderr)) return false;
  }
  std::string error;
  if (!bus->open(config.lcm.url, &error)) {
    std::fprintf(stderr, "suture %s: %s\n", command, error.c_str());
    return false;
  }
  return true;
}

const msgs::Keyring* load_process_keyring(const char* command, const RunConfig& config, msgs::Keyring* ring, bool* ok) {
  *ok = true;
  if (!config.lcm.authenticate) {
    std::fprintf(stderr,
                 "suture %s: authentication off (/lcm/authenticate false): any process on the bus can send "
                 "MTMx/state and MTMx/servo_cf (docs/security.md)\n",
                 command);
    return nullptr;
  }
  std::string error;
  if (!msgs::load_keyring(config.lcm.key_file, ring, &error)) {
    std::fprintf(stderr, "suture %s: %s\n", command, error.c_str());
    *ok = false;
    return nullptr;
  }
  return ring;
}

uint32_t telemetry_decimation(const RunConfig& config) {
  const double ratio = config.loop.rate_hz / config.lcm.telemetry_rate_hz;
  return ratio <= 1.0 ? 1u : static_cast<uint32_t>(std::lround(ratio));
}

bool open_process_telemetry(const RunConfig& config, msgs::Bus& bus, const char* loop_stats_channel,
                            msgs::AssistTelemetrySettings assist_settings, msgs::Telemetry* joints,
                            msgs::AssistTelemetry* telemetry, std::string* error) {
  msgs::TelemetrySettings js;
  js.decimation = telemetry_decimation(config);
  js.rate_hz = config.loop.rate_hz;
  js.deferred = config.lcm.deferred_telemetry;
  js.queue_depth = 1024;
  js.loop_stats_channel = loop_stats_channel;
  if (!joints->open(bus, js, error)) return false;
  assist_settings.decimation = js.decimation;
  assist_settings.deferred = config.lcm.deferred_telemetry;
  assist_settings.queue_depth = 1024;
  if (!telemetry->open(bus, assist_settings, error)) return false;
  if (config.lcm.deferred_telemetry) {
    joints->start_worker(1);
    telemetry->start_worker(1);
  }
  return true;
}

bool load_script_on_sim(const ProcessOptions& options, const OpenedBackend& backend, const ArmSet& arms,
                        std::string* error, OperatorScriptPlayer* player) {
  if (options.script_path.empty()) return true;
  auto* sim = static_cast<sim::SimBackend*>(backend.typed);
  if (!sim) {
    *error = "--script drives the simulated operator: it needs /hal/backend \"sim\"";
    return false;
  }
  Pose start[sim::kHandCount];
  for (int h = 0; h < sim::kHandCount; ++h) {
    if (!sim->present(h) || !arms.present[h]) continue;
    ModelWorkspace ws = arms.workspace[h];
    forward_kinematics(arms.model[h], ws, sim->arm(h).position());
    start[h] = arms.base_in_world[h] * frame_pose(arms.model[h], ws, arms.tip_frame[h]);
  }
  if (!player) return load_operator_script(options.script_path.c_str(), sim->scripted_operator(), start, error);
  OperatorScript script;
  if (!parse_operator_script(options.script_path.c_str(), start, &script, error)) return false;
  if (!player->start(std::move(script), &sim->scripted_operator(), error)) {
    *error = options.script_path + ": " + *error;
    return false;
  }
  return true;
}

uint64_t duration_ticks(const ProcessOptions& options, const RunConfig& config) {
  if (!(options.duration_s > 0.0)) return UINT64_MAX;
  return static_cast<uint64_t>(std::llround(options.duration_s * config.loop.rate_hz));
}

void report_event_log(const char* command, msgs::EventLogRecorder& recorder) {
  if (!recorder.is_open()) return;
  recorder.close();
  std::printf("suture %s: log %s: %llu events (%llu received, %llu dropped: %llu missing by sequence number, "
              "%llu in the recorder; %llu out of sequence)\n",
              command, recorder.path().c_str(), static_cast<unsigned long long>(recorder.events_written()),
              static_cast<unsigned long long>(recorder.events_received()),
              static_cast<unsigned long long>(recorder.events_dropped()),
              static_cast<unsigned long long>(recorder.events_missing()),
              static_cast<unsigned long long>(recorder.events_dropped_by_recorder()),
              static_cast<unsigned long long>(recorder.events_out_of_sequence()));
}

}  // namespace suture::app
