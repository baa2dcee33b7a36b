// What the momentum observer needs each tick, in one O(n) pass over the chain:
//   p = M(q) qd,   C^T(q, qd) qd,   g(q)
// With h_k = I_k v_k the spatial momentum of body k (world frame) and H_j = sum_{k>=j} h_k:
//   p_j = S_j . H_j,   (C^T qd)_j = (v_j x S_j) . H_j,   g_j = S_j . sum_{k>=j} I_k (0, -g)
// (for the C of dynamics.h, B_k^T v_k = 0, so only the Jdot_k^T I_k v_k part remains).
// Same C as coriolis_matrix(), without forming it. No allocation, no throw.
#pragma once

#include "core/model/model.h"

namespace suture {

void observer_terms(const RobotModel& model, ModelWorkspace& ws, const JointVector& q, const JointVector& qd,
                    JointVector& momentum, JointVector& coriolis_transpose_qd, JointVector& gravity);

// The same terms from the kinematics already in ws: forward_kinematics(model, ws, q) must be the
// last thing that ran on ws (the control tick has just done it for the tip pose and Jacobian, so
// the pass is not repeated). With mass != nullptr it also gives M(q), the composite rigid body
// algorithm on the composite inertias the gravity sum already accumulates (what mass_matrix()
// gives, without its own kinematics pass). ws keeps the kinematics of q.
void observer_terms_from_kinematics(const RobotModel& model, ModelWorkspace& ws, const JointVector& qd,
                                    JointVector& momentum, JointVector& coriolis_transpose_qd, JointVector& gravity,
                                    JointMatrix* mass = nullptr);

}  // namespace suture
