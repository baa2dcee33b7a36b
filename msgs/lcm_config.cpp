// The rows of /lcm (lcm_config.h).
#include "msgs/lcm_config.h"

#include "core/config/config_key_rows.h"

namespace suture {
namespace {

using namespace config_rows;
#define BIND(T, member) BIND_IN(LcmConfig, T, member)

const ConfigKey kLcmKeys[] = {
    string_key("/url", BIND(char[kConfigPathLength], url), "\"udpm://239.255.76.67:7667?ttl=0\"",
             "LCM URL of the bus (ttl=0: this host only; ttl=1 and a multicast route for two hosts)."),
    number_key("/master_state_max_age_s", BIND(double, master_state_max_age_s), "0.005", 0.0005, 10, "s",
               "suture slave: master state older than this is lost: slaves hold, the assist faults."),
    number_key("/master_command_max_age_s", BIND(double, master_command_max_age_s), "0.005", 0.0005, 10,
               "s", "suture master: a command older than this is lost: the master's amplifiers go off."),
    number_key("/telemetry_rate_hz", BIND(double, telemetry_rate_hz), "1000", 1, 5000, "Hz",
               "Rate of the published arm states and status (at most the loop rate: every tick)."),
    bool_key("/deferred_telemetry", BIND(bool, deferred_telemetry), "true",
             "Publish telemetry from a worker thread (the tick only copies); false: in the tick."),
    bool_key("/authenticate", BIND(bool, authenticate), "false",
             "suture master/slave: sign MTMx/state and MTMx/servo_cf and refuse unsigned ones (docs/security.md)."),
    required_if(path_key("/key_file", BIND(char[kConfigPathLength], key_file), nullptr,
                         "Keyring of `suture keygen` (relative: to the config file); refused unless mode 0600."),
                "/authenticate"),
    number_key("/auth_window_s", BIND(double, auth_window_s), "0.05", 0.001, 10, "s",
               "Authenticated messages whose envelope stamp is further than this from the receiver's clock are refused."),
};

#undef BIND

}  // namespace

ConfigRows<LcmConfig> lcm_config_rows() {
  return ConfigRows<LcmConfig>{kLcmKeys, static_cast<int>(sizeof kLcmKeys / sizeof kLcmKeys[0])};
}

}  // namespace suture
