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

}  // namespace suture
