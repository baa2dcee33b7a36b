#include "core/estimation/momentum_observer.h"

#include <Eigen/Cholesky>

#include "core/model/dynamics.h"
#include "core/model/momentum.h"
#include "core/model/small_cholesky.h"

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
  return observer_update_from_terms(obs, momentum, coriolis_transpose_qd, g, tau, dt);
}

const JointVector& observer_update_from_terms(MomentumObserver& obs, const JointVector& momentum,
                                              const JointVector& coriolis_transpose_qd, const JointVector& gravity,
                                              const JointVector& tau, double dt) {
  if (!obs.started) {
    obs.initial_momentum = momentum;
    obs.integral = JointVector::Zero(momentum.size());
    obs.residual = JointVector::Zero(momentum.size());
    obs.started = true;
    return obs.residual;
  }
  obs.integral += (tau + coriolis_transpose_qd - gravity + obs.residual) * dt;
  obs.residual = obs.gain * (momentum - obs.initial_momentum - obs.integral);
  return obs.residual;
}

// J J^T and J r written out over the (at most kMaxJoints) columns: Eigen's product with a
// dynamic inner size goes through its general matrix kernel.
Vec6 damped_wrench(const Jacobian& J, const JointVector& residual, double lambda) {
  const int n = static_cast<int>(J.cols());
  const double* Jd = J.data();  // column-major 6 x n
  Mat6 A = Mat6::Zero();
  Vec6 b = Vec6::Zero();
  for (int k = 0; k < n; ++k) {
    const double* col = Jd + 6 * k;
    const double rk = residual[k];
    for (int c = 0; c < 6; ++c) {
      b[c] += col[c] * rk;
      for (int r = c; r < 6; ++r) A(r, c) += col[r] * col[c];
    }
  }
  for (int c = 0; c < 6; ++c) {
    A(c, c) += lambda * lambda;
    for (int r = c + 1; r < 6; ++r) A(c, r) = A(r, c);
  }
  if (lambda > 0.0) {
    SmallCholesky<6> cholesky;
    if (cholesky.factor(A, 6)) {
      cholesky.solve_in_place(b);
      return b;
    }
  }
  return A.ldlt().solve(b);  // the pivoting handles a singular J J^T (lambda = 0)
}

}  // namespace suture
