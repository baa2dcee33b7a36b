#include "core/model/kinematics.h"

#include <Eigen/Geometry>
#include <cstring>

#include "core/model/spatial.h"

namespace suture {

int find_frame(const RobotModel& model, const char* name) {
  for (int i = 0; i < model.frame_count; ++i) {
    if (std::strcmp(model.frame[i].name, name) == 0) return i;
  }
  return -1;
}

int find_joint(const RobotModel& model, const char* name) {
  for (int i = 0; i < model.dof; ++i) {
    if (std::strcmp(model.joint_name[i], name) == 0) return i;
  }
  return -1;
}

void forward_kinematics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q) {
  Pose parent;
  for (int i = 0; i < model.dof; ++i) {
    const Pose joint = parent * model.joint_origin[i];
    const Vec3 axis_base = joint.R * model.axis[i];
    Pose body = joint;
    if (model.type[i] == JointType::kRevolute) {
      body.R = joint.R * Eigen::AngleAxisd(q[i], model.axis[i]).toRotationMatrix();
      ws.motion_subspace[i] = spatial::join(axis_base, joint.p.cross(axis_base));
    } else {
      body.p = joint.p + axis_base * q[i];
      ws.motion_subspace[i] = spatial::join(Vec3::Zero(), axis_base);
    }
    ws.body_pose[i] = body;
    parent = body;
  }
}

Pose frame_pose(const RobotModel& model, const ModelWorkspace& ws, int frame_index) {
  const NamedFrame& f = model.frame[frame_index];
  if (f.body < 0) return f.offset;
  return ws.body_pose[f.body] * f.offset;
}

void frame_jacobian(const RobotModel& model, const ModelWorkspace& ws, int frame_index,
                    JacobianFrame expressed_in, Jacobian& J) {
  const Pose pose = frame_pose(model, ws, frame_index);
  const int last_body = model.frame[frame_index].body;
  J.setZero(6, model.dof);
  for (int j = 0; j <= last_body; ++j) {
    const Vec3 w = spatial::top(ws.motion_subspace[j]);
    const Vec3 v0 = spatial::bottom(ws.motion_subspace[j]);
    J.block<3, 1>(0, j) = v0 + w.cross(pose.p);
    J.block<3, 1>(3, j) = w;
  }
  if (expressed_in == JacobianFrame::kLocal) {
    const Mat3 Rt = pose.R.transpose();
    for (int j = 0; j <= last_body; ++j) {
      J.block<3, 1>(0, j) = Rt * J.block<3, 1>(0, j);
      J.block<3, 1>(3, j) = Rt * J.block<3, 1>(3, j);
    }
  }
}

}  // namespace suture
