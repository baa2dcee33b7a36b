#include "core/assist/telemanipulation.h"

#include "core/assist/twist_math.h"

namespace suture {

namespace {

// A free master: its reference follows it, so the fixture exerts neither spring nor damper force.
void float_master(const PairState& state, PairCommand* cmd) {
  cmd->master_reference = state.master;
  cmd->master_reference_twist = state.master_twist;
  cmd->fixture_stiffness = 0.0;
}

void capture_offsets(const PairState& state, TelemanipulationMemory* memory) {
  const Mat3& R = state.master_to_slave;
  memory->master_at_engage = state.master;
  memory->slave_at_engage = state.slave_tip;
  memory->orientation_offset = (R * state.master.R).transpose() * state.slave_tip.R;
  memory->slave_reference = state.slave_tip;
}

}  // namespace

void telemanipulation_reset(TelemanipulationMemory* memory) { *memory = TelemanipulationMemory{}; }

void telemanipulation_engage(const TelemanipulationParams& /*params*/, const PairState& state, TelemanipulationMemory* memory) {
  memory->coupled = false;  // established by the first step whose alignment passes
  memory->slave_reference = state.slave_tip;
  memory->jaw_target = state.jaw;
}

double telemanipulation_alignment_error(const TelemanipulationParams& params, const PairState& state) {
  const Mat3 mapped = state.master_to_slave * state.master.R * params.handle_to_tip;
  return rotation_angle(mapped.transpose() * state.slave_tip.R);
}

PairCommand telemanipulation_step(const TelemanipulationParams& params, const PairState& state, TelemanipulationMemory* memory) {
  PairCommand cmd;
  float_master(state, &cmd);
  cmd.alignment_error = telemanipulation_alignment_error(params, state);
  cmd.jaw_target = memory->jaw_target;

  if (state.clutch) {
    memory->coupled = false;  // re-engage with new offsets on release
    cmd.slave_hold = true;
    return cmd;
  }
  if (!memory->coupled) {
    if (!(cmd.alignment_error < params.alignment_tolerance)) {
      cmd.aligned = false;
      cmd.slave_hold = true;
      return cmd;
    }
    capture_offsets(state, memory);
    memory->coupled = true;
  }

  const Mat3& R = state.master_to_slave;
  const double s = params.scale;
  Pose ref;
  ref.p = memory->slave_at_engage.p + s * (R * (state.master.p - memory->master_at_engage.p));
  ref.R = R * state.master.R * memory->orientation_offset;
  memory->slave_reference = ref;

  const Vec6 error = pose_error(ref, state.slave_tip);
  cmd.tracking_error = error.head<3>().norm();
  cmd.tracking_error_angle = error.tail<3>().norm();
  cmd.slave_twist.head<3>() = s * (R * state.master_twist.head<3>()) + params.position_gain * error.head<3>();
  cmd.slave_twist.tail<3>() = R * state.master_twist.tail<3>() + params.orientation_gain * error.tail<3>();

  const double jaw_goal = params.jaw_scale * state.gripper + params.jaw_offset;
  const double jaw = rate_limit(memory->jaw_target, jaw_goal, params.jaw_rate_max, state.dt);
  cmd.jaw_rate = state.dt > 0.0 ? (jaw - memory->jaw_target) / state.dt : 0.0;
  cmd.jaw_target = jaw;
  memory->jaw_target = jaw;
  return cmd;
}

}  // namespace suture
