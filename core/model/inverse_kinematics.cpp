#include "core/model/inverse_kinematics.h"

#include <Eigen/Cholesky>
#include <algorithm>

#include "core/model/kinematics.h"

namespace suture {
namespace {

Vec3 orientation_error(const Mat3& desired, const Mat3& actual) {
  const Eigen::AngleAxisd aa(desired * actual.transpose());
  return aa.axis() * aa.angle();
}

}  // namespace

IkResult solve_frame_pose(const RobotModel& model, ModelWorkspace& ws, int frame, const Pose& target,
                          const IkSettings& s, JointVector& q) {
  IkResult result;
  const int n = std::min(s.joints, model.dof);
  Jacobian J;
  for (result.iterations = 0; result.iterations < s.max_iterations; ++result.iterations) {
    forward_kinematics(model, ws, q);
    const Pose pose = frame_pose(model, ws, frame);
    Vec6 error;
    error.head<3>() = target.p - pose.p;
    error.tail<3>() = orientation_error(target.R, pose.R);
    result.position_error = error.head<3>().norm();
    result.angle_error = error.tail<3>().norm();
    if (result.position_error < s.position_tolerance && result.angle_error < s.angle_tolerance) {
      result.converged = true;
      break;
    }
    frame_jacobian(model, ws, frame, JacobianFrame::kWorld, J);
    const Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxJoints> A = J.leftCols(n);
    Eigen::Matrix<double, 6, 6> JJt = A * A.transpose();
    JJt.diagonal().array() += s.damping * s.damping;
    const JointVector step = A.transpose() * JJt.ldlt().solve(error);
    for (int i = 0; i < n; ++i) {
      q[i] = std::clamp(q[i] + step[i], model.position_min[i], model.position_max[i]);
    }
  }
  return result;
}

}  // namespace suture
