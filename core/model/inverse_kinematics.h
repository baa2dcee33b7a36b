// Position inverse kinematics for set-up (placing an arm at a pose before a run, finding a start
// configuration): damped least-squares iterations on the frame's geometric Jacobian. Not for
// the control tick (the slave's per-tick solver is core/assist/slave_ik.h).
#pragma once

#include "core/model/model.h"

namespace suture {

struct IkSettings {
  int joints = kMaxJoints;       // solve with the first `joints` joints (e.g. 6: the PSM without its jaw)
  int max_iterations = 200;
  double position_tolerance = 1e-7;  // m
  double angle_tolerance = 1e-6;     // rad
  double damping = 1e-3;
};

struct IkResult {
  bool converged = false;
  int iterations = 0;
  double position_error = 0.0;
  double angle_error = 0.0;
};

// q: the initial guess in, the solution out (always within the joint limits).
IkResult solve_frame_pose(const RobotModel& model, ModelWorkspace& ws, int frame, const Pose& target_in_base,
                          const IkSettings& settings, JointVector& q);

}  // namespace suture
