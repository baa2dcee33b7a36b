#include "core/control/gravity_hold.h"

#include <cmath>

#include "core/model/dynamics.h"

namespace suture {

bool gravity_hold_tick(void* context, const hal_input_frame& in, hal_output_frame& out) {
  ArmSet& arms = *static_cast<GravityHoldController*>(context)->arms;
  for (int a = 0; a < kArmCount; ++a) {
    hal_arm_output& cmd = out.arm[a];
    if (!arms.present[a] || !in.arm[a].present) {
      cmd.mode = HAL_MODE_DISABLED;
      cmd.amplifier_enable = 0;
      continue;
    }
    const RobotModel& model = arms.model[a];
    JointVector q(model.dof);
    for (int i = 0; i < model.dof; ++i) {
      if (!std::isfinite(in.arm[a].position[i])) return false;
      q[i] = in.arm[a].position[i];
    }
    cmd.amplifier_enable = 1;
    if (arm_is_master(a)) {
      JointVector g;
      gravity_torques(model, arms.workspace[a], q, g);
      cmd.mode = HAL_MODE_EFFORT;
      for (int i = 0; i < model.dof; ++i) cmd.effort[i] = g[i];
      cmd.effort[HAL_MTM_GRIPPER_AXIS] = 0.0;
    } else {
      cmd.mode = HAL_MODE_HOLD;
      for (int i = 0; i < model.dof; ++i) {
        cmd.position[i] = in.arm[a].position[i];
        cmd.velocity[i] = 0.0;
        cmd.effort[i] = 0.0;
      }
    }
  }
  return true;
}

}  // namespace suture
