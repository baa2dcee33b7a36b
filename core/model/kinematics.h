// Forward kinematics and geometric Jacobians over (model, workspace). No allocation, no throw.
#pragma once

#include "core/model/model.h"

namespace suture {

// Computes every body pose in the base for joint positions q (size model.dof) into ws.body_pose,
// and the world-frame joint motion subspaces the dynamics reuse.
void forward_kinematics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q);

// Pose of a named frame in the base; valid after forward_kinematics() on the same q.
Pose frame_pose(const RobotModel& model, const ModelWorkspace& ws, int frame_index);

enum class JacobianFrame : uint8_t {
  kWorld,  // twist of the frame's origin, expressed in base axes
  kLocal,  // the same twist expressed in the frame's own axes
};

// Geometric Jacobian of a named frame, 6 x dof, rows [linear; angular]; valid after
// forward_kinematics() on the same q. Joints behind the frame contribute zero columns.
void frame_jacobian(const RobotModel& model, const ModelWorkspace& ws, int frame_index,
                    JacobianFrame expressed_in, Jacobian& J);

}  // namespace suture
