// The FPGA backend's joint servo. The boards only drive motor currents, so HAL_MODE_HOLD,
// POSITION and VELOCITY are closed on the host, once per control period, as the dVRK's PID
// does: the same law as the simulated arms' servo (sim_hal/arm_sim.h), computed explicitly:
//   tau = Kp (q_ref - q) + Kd (qd_ref - qd) [+ g(q)], saturated at the URDF effort limit.
// HOLD holds the position where HOLD began; VELOCITY integrates the commanded velocity from the
// position where VELOCITY began; POSITION takes the command's position and velocity fields.
// EFFORT passes the efforts through (saturated); DISABLED and an off amplifier give zero.
// Entering a mode captures the measured position. Nothing allocates.
#pragma once

#include "core/model/model.h"
#include "hal/hal.h"

namespace suture::fpga {

struct JointServo {
  int axes = 0;
  double kp[kMaxJoints] = {};
  double kd[kMaxJoints] = {};
  bool gravity = true;
  hal_command_mode active = HAL_MODE_DISABLED;
  double anchor[kMaxJoints] = {};
};

inline bool servo_mode(hal_command_mode mode) {
  return mode == HAL_MODE_HOLD || mode == HAL_MODE_POSITION || mode == HAL_MODE_VELOCITY;
}

// Joint efforts for `command` at the measured state. `enabled` false (amplifier off, or the
// backend holding the arm safe) means DISABLED. `gravity` is g(q) of the arm's model (read only
// in servo modes with servo.gravity set). `dt`: the control period, s.
void servo_efforts(JointServo& servo, const RobotModel& model, const hal_arm_output& command, bool enabled,
                   const double* q, const double* qd, const double* gravity, double dt, double* tau);

}  // namespace suture::fpga
