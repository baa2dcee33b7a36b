#include "core/estimation/momentum_observer.h"

#include <Eigen/Cholesky>

#include "core/model/dynamics.h"

namespace suture {

void observer_reset(MomentumObserver& obs, const RobotModel& model, ModelWorkspace& ws, const JointVector& q,
                    const JointVector& qd) {
  JointMatrix M;
  mass_matrix(model, ws, q, M);
  obs.initial_momentum = M * qd;
  obs.integral = JointVector::Zero(model.dof);
  obs.residual = JointVector::Zero(model.dof);
  obs.started = true;
}

const JointVector& observer_update(MomentumObserver& obs, const RobotModel& model, ModelWorkspace& ws,
                                   const JointVector& q, const JointVector& qd, const JointVector& tau, double dt) {
  if (!obs.started) {
    observer_reset(obs, model, ws, q, qd);
    return obs.residual;
  }
  JointMatrix M, C;
  JointVector g;
  mass_matrix(model, ws, q, M);
  coriolis_matrix(model, ws, q, qd, C);
  gravity_torques(model, ws, q, g);
  obs.integral += (tau + C.transpose() * qd - g + obs.residual) * dt;
  obs.residual = obs.gain * (M * qd - obs.initial_momentum - obs.integral);
  return obs.residual;
}

Vec6 damped_wrench(const Jacobian& J, const JointVector& residual, double lambda) {
  Eigen::Matrix<double, 6, 6> A = J * J.transpose();
  A.diagonal().array() += lambda * lambda;
  const Vec6 b = J * residual;
  return A.ldlt().solve(b);
}

}  // namespace suture
