#include "core/estimation/momentum_observer.h"

#include <Eigen/Cholesky>

#include "core/model/dynamics.h"
#include "core/model/momentum.h"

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
  JointVector momentum, coriolis_transpose_qd, g;
  observer_terms(model, ws, q, qd, momentum, coriolis_transpose_qd, g);
  obs.integral += (tau + coriolis_transpose_qd - g + obs.residual) * dt;
  obs.residual = obs.gain * (momentum - obs.initial_momentum - obs.integral);
  return obs.residual;
}

Vec6 damped_wrench(const Jacobian& J, const JointVector& residual, double lambda) {
  Eigen::Matrix<double, 6, 6> A = J * J.transpose();
  A.diagonal().array() += lambda * lambda;
  const Vec6 b = J * residual;
  return A.ldlt().solve(b);
}

}  // namespace suture
