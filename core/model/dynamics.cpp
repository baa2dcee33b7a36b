// World-frame formulation: every spatial quantity is expressed in base axes at the base origin,
// so composite inertias are plain sums and no per-joint spatial transforms are needed.
#include "core/model/dynamics.h"

#include <Eigen/Cholesky>

#include "core/model/kinematics.h"
#include "core/model/spatial.h"

namespace suture {
namespace {

spatial::Inertia body_inertia(const RobotModel& model, const ModelWorkspace& ws, int i) {
  return spatial::inertia_in_base(model.body[i], ws.body_pose[i]);
}

// Shared by inverse_dynamics, gravity_torques and coriolis_torques. Expects forward_kinematics
// already run on q. include_gravity adds the base acceleration -g (the usual RNEA trick).
void newton_euler(const RobotModel& model, ModelWorkspace& ws, const JointVector& qd,
                  const JointVector* qdd, bool include_gravity, JointVector& tau) {
  const int n = model.dof;
  Vec6 v = Vec6::Zero();
  Vec6 a = include_gravity ? spatial::join(Vec3::Zero(), -model.gravity_base) : Vec6::Zero();
  for (int i = 0; i < n; ++i) {
    const Vec6& S = ws.motion_subspace[i];
    v += S * qd[i];
    a += spatial::cross_motion(v, S) * qd[i];
    if (qdd) a += S * (*qdd)[i];
    const spatial::Inertia I = body_inertia(model, ws, i);
    ws.velocity[i] = v;
    ws.acceleration[i] = a;
    ws.force[i] = I.apply(a) + spatial::cross_force(v, I.apply(v));
  }
  tau.resize(n);
  Vec6 transmitted = Vec6::Zero();
  for (int i = n - 1; i >= 0; --i) {
    transmitted += ws.force[i];
    tau[i] = ws.motion_subspace[i].dot(transmitted);
  }
}

}  // namespace

void inverse_dynamics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                      const JointVector& qd, const JointVector& qdd, JointVector& tau) {
  forward_kinematics(model, ws, q);
  newton_euler(model, ws, qd, &qdd, true, tau);
}

void gravity_torques(const RobotModel& model, ModelWorkspace& ws, const JointVector& q, JointVector& g) {
  forward_kinematics(model, ws, q);
  const JointVector zero = JointVector::Zero(model.dof);
  newton_euler(model, ws, zero, nullptr, true, g);
}

void coriolis_torques(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                      const JointVector& qd, JointVector& c) {
  forward_kinematics(model, ws, q);
  newton_euler(model, ws, qd, nullptr, false, c);
}

void mass_matrix(const RobotModel& model, ModelWorkspace& ws, const JointVector& q, JointMatrix& M) {
  forward_kinematics(model, ws, q);
  const int n = model.dof;
  M.resize(n, n);
  spatial::Inertia composite;
  for (int i = n - 1; i >= 0; --i) {
    composite.add(body_inertia(model, ws, i));
    const Vec6 F = composite.apply(ws.motion_subspace[i]);
    for (int j = 0; j <= i; ++j) {
      M(i, j) = ws.motion_subspace[j].dot(F);
      M(j, i) = M(i, j);
    }
  }
}

// C = sum_k J_k^T (I_k Jdot_k + B_k J_k) with B(v, I) s = 1/2 (v x* I s + s x* I v - I (v x s)),
// the factorisation for which Mdot - 2C is skew-symmetric.
void coriolis_matrix(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                     const JointVector& qd, JointMatrix& C) {
  forward_kinematics(model, ws, q);
  const int n = model.dof;
  C.resize(n, n);
  spatial::Inertia inertia[kMaxJoints];
  Vec6 momentum[kMaxJoints];
  Vec6 v = Vec6::Zero();
  for (int k = 0; k < n; ++k) {
    v += ws.motion_subspace[k] * qd[k];
    ws.velocity[k] = v;
    inertia[k] = body_inertia(model, ws, k);
    momentum[k] = inertia[k].apply(v);
  }
  for (int j = 0; j < n; ++j) {
    const Vec6& Sj = ws.motion_subspace[j];
    const Vec6 Sj_dot = spatial::cross_motion(ws.velocity[j], Sj);
    Vec6 acc = Vec6::Zero();
    for (int k = n - 1; k >= j; --k) {
      const Vec6& vk = ws.velocity[k];
      const Vec6 B_Sj = 0.5 * (spatial::cross_force(vk, inertia[k].apply(Sj)) +
                               spatial::cross_force(Sj, momentum[k]) -
                               inertia[k].apply(spatial::cross_motion(vk, Sj)));
      acc += inertia[k].apply(Sj_dot) + B_Sj;
      C(k, j) = ws.motion_subspace[k].dot(acc);
    }
    for (int i = 0; i < j; ++i) C(i, j) = ws.motion_subspace[i].dot(acc);
  }
}

void forward_dynamics(const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                      const JointVector& qd, const JointVector& tau, JointVector& qdd) {
  JointMatrix M;
  mass_matrix(model, ws, q, M);
  JointVector bias;
  newton_euler(model, ws, qd, nullptr, true, bias);
  const Eigen::LLT<JointMatrix> llt(M);
  qdd = llt.solve(tau - bias);
}

}  // namespace suture
