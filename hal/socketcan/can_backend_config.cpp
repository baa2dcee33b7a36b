// The socketcan backend's configuration from suture::Config: buses, nodes, scaling and limits
// (the URDFs are read for the limits), each refusal naming the key (socketcan_backend.h).
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "core/model/urdf_loader.h"
#include "hal/socketcan/can_scaling.h"
#include "hal/socketcan/socketcan_backend.h"

namespace suture::can {

bool can_backend_config_from(const Config& config, const SocketCanConfig& s, CanBackendConfig* out,
                             std::string* error) {
  CanBackendConfig c;
  std::snprintf(c.source_file, sizeof c.source_file, "%s", config.source_file);
  c.bitrate_bps = s.bitrate_bps;
  c.frame_format = s.frame_format;
  c.fd_data_bitrate_bps = s.fd_data_bitrate_bps;
  c.fd_bit_rate_switch = s.fd_bit_rate_switch;
  c.rate_hz = config.loop.rate_hz;
  c.slave_mode = s.slave_mode;
  c.heartbeat_period_ms = s.heartbeat_period_ms;
  c.heartbeat_timeout_ms = s.heartbeat_timeout_ms;
  c.pdo_timeout_periods = s.pdo_timeout_periods;
  c.read_deadline_fraction = s.read_deadline_fraction;
  c.startup_timeout_ms = s.startup_timeout_ms;
  c.clock = s.clock;
  c.sync_read_timeout_ms = s.sync_read_timeout_ms;
  c.io_node = s.io_node;
  c.trocar_node[0] = s.trocar_node[0];
  c.trocar_node[1] = s.trocar_node[1];
  c.trocar_force_lsb_N = s.trocar_force_lsb_N;
  const std::string label = std::string(config.source_file) + ": ";
  if (s.heartbeat_timeout_ms <= s.heartbeat_period_ms) {
    *error = label + "/hal/socketcan/heartbeat_timeout_ms: " + std::to_string(s.heartbeat_timeout_ms) +
             " ms must exceed /hal/socketcan/heartbeat_period_ms (" + std::to_string(s.heartbeat_period_ms) + " ms)";
    return false;
  }
  if (s.frame_format == CanFrameFormat::kFd && s.fd_bit_rate_switch && s.fd_data_bitrate_bps < s.bitrate_bps) {
    *error = label + "/hal/socketcan/fd/data_bitrate_bps: " + std::to_string(s.fd_data_bitrate_bps) +
             " bit/s is below the nominal /hal/socketcan/bitrate_bps (" + std::to_string(s.bitrate_bps) +
             " bit/s); the data phase of a CAN FD frame is at least as fast";
    return false;
  }
  auto bus_of = [&](const char* name) {
    for (int b = 0; b < c.bus_count; ++b) {
      if (!std::strcmp(c.bus_interface[b], name)) return b;
    }
    if (c.bus_count == kMaxBuses) return -1;
    std::snprintf(c.bus_interface[c.bus_count], sizeof c.bus_interface[c.bus_count], "%s", name);
    return c.bus_count++;
  };
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    CanArmSetup& arm = c.arms[a];
    const CanArmConfig& from = s.arms[a];
    arm.present = config.arms[a].present;
    if (!arm.present) continue;
    arm.bus = bus_of(from.interface);
    if (arm.bus < 0) {
      *error = label + "/hal/socketcan/arms/" + hal_arm_name(a) + "/interface: \"" + from.interface +
               "\" would be a fifth bus; at most " + std::to_string(kMaxBuses) + " are supported";
      return false;
    }
    arm.first_node = from.first_node;
    arm.axis_count = arm_is_master(a) ? HAL_MTM_GRIPPER_AXIS + 1 : HAL_PSM_JAW_AXIS + 1;
    arm.current_lsb_A = from.current_lsb_A;
    RobotModel model;
    LoadError load_error;
    if (!load_urdf(config.arms[a].urdf, &model, &load_error)) {
      *error = label + "/arms/" + hal_arm_name(a) + "/urdf: " + load_error.message;
      return false;
    }
    if (model.dof != arm.axis_count) {
      *error = label + "/arms/" + hal_arm_name(a) + "/urdf: " + std::to_string(model.dof) + " moving joints; the " +
               hal_arm_name(a) + " drives are " + std::to_string(arm.axis_count) + " axes";
      return false;
    }
    for (int i = 0; i < arm.axis_count; ++i) {
      arm.counts_per_unit[i] = from.counts_per_unit[i];
      arm.velocity_lsb[i] = from.velocity_lsb[i];
      arm.torque_per_amp[i] = from.torque_per_amp[i];
      arm.effort_limit[i] = model.effort_max[i];
      arm.velocity_limit[i] = model.velocity_max[i];
      arm.position_limit[i] = std::fmax(std::fabs(model.position_min[i]), std::fabs(model.position_max[i]));
    }
  }
  c.io_bus = bus_of(s.io_interface);
  if (c.io_bus < 0) {
    *error = label + "/hal/socketcan/io/interface: \"" + s.io_interface + "\" would be a fifth bus";
    return false;
  }
  NodeTable table;
  if (!build_node_table(c, &table, error)) {
    *error = label + *error;
    return false;
  }
  *out = c;
  return true;
}

}  // namespace suture::can
