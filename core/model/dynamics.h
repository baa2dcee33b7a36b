// Rigid-body dynamics over (model, workspace): the equation of motion
//   M(q) qdd + C(q, qd) qd + g(q) = tau
// with the Coriolis matrix chosen so that Mdot - 2C is skew-symmetric (what the momentum
// observer relies on). All functions recompute the kinematics they need. No allocation, no throw.
#pragma once

#include "core/model/model.h"

namespace suture {

// tau = M qdd + C qd + g (recursive Newton-Euler).
void inverse_dynamics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                      const JointVector& qd, const JointVector& qdd, JointVector& tau);

// Joint-space mass matrix M(q), symmetric positive definite (composite rigid body algorithm).
void mass_matrix(const RobotModel& model, ModelWorkspace& ws, const JointVector& q, JointMatrix& M);

// g(q): the torques that hold the arm still against gravity.
void gravity_torques(const RobotModel& model, ModelWorkspace& ws, const JointVector& q, JointVector& g);

// C(q, qd) qd: Coriolis and centrifugal torques, gravity excluded.
void coriolis_torques(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                      const JointVector& qd, JointVector& c);

// The Coriolis matrix C(q, qd) with Mdot - 2C skew-symmetric.
void coriolis_matrix(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                     const JointVector& qd, JointMatrix& C);

// qdd = M^-1 (tau - C qd - g): the simulator's forward dynamics.
void forward_dynamics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                      const JointVector& qd, const JointVector& tau, JointVector& qdd);

}  // namespace suture
