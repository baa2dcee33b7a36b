// What `suture run`, `suture master` and `suture slave` share: their command line, the stop
// signals, the bus (with the multicast route check), the telemetry publishers at the configured
// rate, the optional event log, and the operator script on the simulated HAL.
#pragma once

#include <cstdint>
#include <string>

#include "app/backends.h"
#include "app/install_paths.h"
#include "app/operator_script.h"
#include "app/run_config.h"
#include "core/robot/arm_set.h"
#include "msgs/assist_telemetry.h"
#include "msgs/event_log.h"
#include "msgs/lcm_bus.h"
#include "msgs/telemetry.h"

namespace suture::app {

struct ProcessOptions {
  std::string config_path = default_config_file("default.json");
  std::string lcm_url;      // "" = /lcm/url of the configuration
  double duration_s = 0.0;  // 0: until SIGINT or SIGTERM; else seconds of the HAL clock
  std::string log_path;     // record every message of the bus into this LCM log
  std::string script_path;  // operator script (sim backend only)
};

// Parses --config F, --lcm-url U, --duration S, --log PATH, --script F, --help. Returns -1 to
// go on, else the exit code (0 after --help, 2 for a bad argument, with the usage on stderr).
int parse_process_options(const char* command, const char* usage, int argc, char** argv, ProcessOptions* options);

// SIGINT and SIGTERM set the returned flag (the loop's stop argument).
const volatile bool* install_stop_signals();

// Loads and validates the configuration, then applies the command-line URL.
bool load_process_config(const char* command, const ProcessOptions& options, RunConfig* config);

// Opens the bus on config.lcm.url; for udpm:// first checks that a message comes back (the
// multicast route) and prints how to fix it if not.
bool open_process_bus(const char* command, const RunConfig& config, msgs::Bus* bus);

// /lcm/authenticate true: loads /lcm/key_file into *ring (refused when others may read it) and
// returns ring; false: prints that the teleoperation channels are unsigned and returns null.
// *ok is false when the key file is refused (the message is printed).
const msgs::Keyring* load_process_keyring(const char* command, const RunConfig& config, msgs::Keyring* ring, bool* ok);

// Telemetry at /lcm/telemetry_rate_hz (a decimation of the loop rate), deferred or inline as
// /lcm/deferred_telemetry says; the workers are started. loop_stats_channel names the process.
bool open_process_telemetry(const RunConfig& config, msgs::Bus& bus, const char* loop_stats_channel,
                            msgs::AssistTelemetrySettings assist_settings, msgs::Telemetry* joints,
                            msgs::AssistTelemetry* telemetry, std::string* error);
uint32_t telemetry_decimation(const RunConfig& config);

// The handles' world poses at the start (FK of the simulated MTMs) and the operator script. With
// a player, a script with `repeat` is played by it (the caller feeds it from the tick:
// OperatorScriptPlayer::wrap); without one such a script is refused.
bool load_script_on_sim(const ProcessOptions& options, const OpenedBackend& backend, const ArmSet& arms,
                        std::string* error, OperatorScriptPlayer* player = nullptr);

// Ticks for the duration (UINT64_MAX without one).
uint64_t duration_ticks(const ProcessOptions& options, const RunConfig& config);

// "N events in PATH (M dropped)" after closing the recorder.
void report_event_log(const char* command, msgs::EventLogRecorder& recorder);

}  // namespace suture::app
