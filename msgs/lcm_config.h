// The LCM layer's configuration, /lcm/... of the run's file: the bus and the split master/slave
// run (docs/lcm.md). Its rows are a section of the table engine (core/config/config_table.h);
// app/run_config.cpp binds it with the others.
#pragma once

#include "core/config/config.h"

namespace suture {

// LCM messaging (msgs/, docs/lcm.md): the bus and the split master/slave run.
struct LcmConfig {
  char url[kConfigPathLength] = "udpm://239.255.76.67:7667?ttl=0";
  double master_state_max_age_s = 0.005;     // the slave holds when the master state is older
  double master_command_max_age_s = 0.005;   // the master disables when the command is older
  double telemetry_rate_hz = 1000.0;         // capped at the loop rate: every tick by default
  bool deferred_telemetry = true;            // publish from a worker thread, not in the tick
  // Authenticated MTMx/state and MTMx/servo_cf (msgs/auth.h, docs/security.md).
  bool authenticate = false;                 // sign and require the envelope on those channels
  char key_file[kConfigPathLength] = {};     // the keyring (suture keygen), mode 0600
  double auth_window_s = 0.05;               // |receiver clock - envelope stamp| accepted
};

// The rows of /lcm (paths below the section's prefix).
ConfigRows<LcmConfig> lcm_config_rows();

}  // namespace suture
