#include "hal/fpga/joint_servo.h"

#include <cmath>

namespace suture::fpga {
namespace {

double saturate(double value, double limit) {
  if (!(limit > 0.0)) return value;  // a URDF effort of 0: no limit given
  return value > limit ? limit : (value < -limit ? -limit : value);
}

}  // namespace

void servo_efforts(JointServo& servo, const RobotModel& model, const hal_arm_output& command, bool enabled,
                   const double* q, const double* qd, const double* gravity, double dt, double* tau) {
  hal_command_mode wanted = enabled && command.amplifier_enable ? command.mode : HAL_MODE_DISABLED;
  if (wanted != HAL_MODE_HOLD && wanted != HAL_MODE_EFFORT && wanted != HAL_MODE_POSITION &&
      wanted != HAL_MODE_VELOCITY) {
    wanted = HAL_MODE_DISABLED;
  }
  if (wanted != servo.active) {
    for (int i = 0; i < servo.axes; ++i) servo.anchor[i] = q[i];
    servo.active = wanted;
  }
  const bool add_gravity = servo.gravity && servo_mode(wanted);
  for (int i = 0; i < servo.axes; ++i) {
    double reference = 0.0, reference_velocity = 0.0;
    switch (wanted) {
      case HAL_MODE_EFFORT:
        tau[i] = saturate(command.effort[i], model.effort_max[i]);
        continue;
      case HAL_MODE_HOLD:
        reference = servo.anchor[i];
        break;
      case HAL_MODE_POSITION:
        reference = command.position[i];
        reference_velocity = command.velocity[i];
        break;
      case HAL_MODE_VELOCITY:
        servo.anchor[i] += command.velocity[i] * dt;
        reference = servo.anchor[i];
        reference_velocity = command.velocity[i];
        break;
      default:
        tau[i] = 0.0;
        continue;
    }
    const double effort = servo.kp[i] * (reference - q[i]) + servo.kd[i] * (reference_velocity - qd[i]) +
                          (add_gravity ? gravity[i] : 0.0);
    tau[i] = saturate(effort, model.effort_max[i]);
  }
}

}  // namespace suture::fpga
