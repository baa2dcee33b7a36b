// The momentum observer recovers a known external wrench on the right master: its residual is
// a first-order lag of J^T F with time constant 1/K_I, and the damped inverse returns F.
#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <random>

#include "core/estimation/momentum_observer.h"
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/momentum.h"
#include "core/model/urdf_loader.h"
#include "test/support/alloc_counter.h"

using namespace suture;

namespace {

struct Master {
  RobotModel model;
  ModelWorkspace ws;      // for the plant
  ModelWorkspace obs_ws;  // for the observer
  int handle = -1;
};

void load_master(Master& m) {
  LoadError error;
  ASSERT_TRUE(load_urdf(SUTURE_SOURCE_DIR "/config/urdf/mtmr.urdf", &m.model, &error)) << error.message;
  m.handle = find_frame(m.model, "handle");
  ASSERT_GE(m.handle, 0);
}

JointVector start_pose(int n) {
  JointVector q = JointVector::Zero(n);
  const double values[] = {0.1, 0.3, -0.2, 0.5, -0.4, 0.2, 0.3, 0.2};
  for (int i = 0; i < n; ++i) q[i] = values[i];
  return q;
}

}  // namespace

TEST(MomentumObserver, RecoversAHandForceWithTheStatedTimeConstant) {
  Master m;
  load_master(m);
  const int n = m.model.dof;
  JointVector q = start_pose(n), qd = JointVector::Zero(n);
  MomentumObserver obs;
  obs.gain = 40.0;
  observer_reset(obs, m.model, m.obs_ws, q, qd);

  const Vec3 hand_force(1.5, -1.0, 2.0);  // N, world = MTM base here
  const double control_dt = 1e-3;
  const int substeps = 10;
  JointVector g, tau_plant, qdd, residual_at_tau;
  Jacobian J;
  Vec6 wrench_true = Vec6::Zero();
  wrench_true.head<3>() = hand_force;
  double residual_ratio_at_tau = 0.0;
  for (int k = 0; k < 400; ++k) {
    // The controller: gravity compensation plus a joint damping that keeps the arm near its pose
    // (scaled by each joint's inertia: a 50 ms time constant, stable for the light wrist joints).
    gravity_torques(m.model, m.obs_ws, q, g);
    JointMatrix M;
    mass_matrix(m.model, m.obs_ws, q, M);
    JointVector tau_cmd = g;
    for (int i = 0; i < n; ++i) tau_cmd[i] -= 20.0 * M(i, i) * qd[i];
    for (int s = 0; s < substeps; ++s) {
      forward_kinematics(m.model, m.ws, q);
      frame_jacobian(m.model, m.ws, m.handle, JacobianFrame::kWorld, J);
      tau_plant = tau_cmd + J.transpose() * wrench_true;
      forward_dynamics(m.model, m.ws, q, qd, tau_plant, qdd);
      qd += qdd * (control_dt / substeps);
      q += qd * (control_dt / substeps);
    }
    observer_update(obs, m.model, m.obs_ws, q, qd, tau_cmd, control_dt);
    if (k + 1 == static_cast<int>(std::lround(1.0 / (obs.gain * control_dt)))) {
      forward_kinematics(m.model, m.ws, q);
      frame_jacobian(m.model, m.ws, m.handle, JacobianFrame::kWorld, J);
      const JointVector expected = J.transpose() * wrench_true;
      residual_ratio_at_tau = obs.residual.dot(expected) / expected.squaredNorm();
    }
  }
  // One time constant: 1 - 1/e of the final value.
  EXPECT_NEAR(residual_ratio_at_tau, 1.0 - std::exp(-1.0), 0.08);
  // After 16 time constants: the wrench itself, force within 5 %.
  forward_kinematics(m.model, m.ws, q);
  frame_jacobian(m.model, m.ws, m.handle, JacobianFrame::kWorld, J);
  const Vec6 estimate = damped_wrench(J, obs.residual, 1e-3);
  EXPECT_NEAR((estimate.head<3>() - hand_force).norm(), 0.0, 0.05 * hand_force.norm())
      << estimate.transpose();
  EXPECT_NEAR(estimate.tail<3>().norm(), 0.0, 0.05);
}

TEST(MomentumObserver, StaysAtZeroWithoutExternalForceWhileTheArmMoves) {
  Master m;
  load_master(m);
  const int n = m.model.dof;
  JointVector q = start_pose(n), qd = JointVector::Zero(n), qdd, g;
  MomentumObserver obs;
  observer_reset(obs, m.model, m.obs_ws, q, qd);
  const double dt = 1e-3;
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    gravity_torques(m.model, m.obs_ws, q, g);
    JointMatrix M;
    mass_matrix(m.model, m.obs_ws, q, M);
    JointVector tau = g;
    for (int i = 0; i < n; ++i) tau[i] += M(i, i) * (2.0 * std::sin(0.01 * k + i) - 5.0 * qd[i]);  // wandering
    for (int s = 0; s < 10; ++s) {
      forward_dynamics(m.model, m.ws, q, qd, tau, qdd);
      qd += qdd * (dt / 10);
      q += qd * (dt / 10);
    }
    observer_update(obs, m.model, m.obs_ws, q, qd, tau, dt);
    worst = std::fmax(worst, obs.residual.cwiseAbs().maxCoeff());
  }
  EXPECT_GT(qd.norm(), 0.05);  // it did move
  EXPECT_LT(worst, 1e-3);      // N m: discretisation error only
}

TEST(MomentumObserver, DampedWrenchInvertsJacobianTranspose) {
  Master m;
  load_master(m);
  JointVector q = start_pose(m.model.dof);
  Jacobian J;
  forward_kinematics(m.model, m.ws, q);
  frame_jacobian(m.model, m.ws, m.handle, JacobianFrame::kWorld, J);
  Vec6 w;
  w << 1.0, -2.0, 0.5, 0.02, -0.01, 0.03;
  const Vec6 back = damped_wrench(J, J.transpose() * w, 0.0);
  EXPECT_NEAR((back - w).norm(), 0.0, 1e-9);
}

// The tick's path (observer_terms_from_kinematics on its own kinematics, then
// observer_update_from_terms) against the observer written out here from the full matrices:
// p = M qd, C^T qd from coriolis_matrix, g from Newton-Euler, p(0) = M(q0) qd0.
TEST(MomentumObserver, UpdateFromTermsMatchesTheFullMatrixObserver) {
  Master m;
  load_master(m);
  const int n = m.model.dof;
  const double dt = 1e-3;
  MomentumObserver obs;
  obs.gain = 50.0;
  JointVector reference_residual, reference_integral, p0;
  double worst = 0.0, largest = 0.0;
  for (int k = 0; k < 600; ++k) {
    const double t = k * dt;
    JointVector q(n), qd(n), tau(n);
    for (int i = 0; i < n; ++i) {
      q[i] = 0.2 * std::sin(2.0 * t + i) + 0.1 * i;
      qd[i] = 0.4 * std::cos(2.0 * t + i);
      tau[i] = 0.3 * std::sin(5.0 * t - i);
    }
    forward_kinematics(m.model, m.ws, q);
    JointVector momentum, coriolis_transpose_qd, gravity;
    observer_terms_from_kinematics(m.model, m.ws, qd, momentum, coriolis_transpose_qd, gravity);
    observer_update_from_terms(obs, momentum, coriolis_transpose_qd, gravity, tau, dt);

    JointMatrix M, C;
    JointVector g;
    mass_matrix(m.model, m.obs_ws, q, M);
    coriolis_matrix(m.model, m.obs_ws, q, qd, C);
    gravity_torques(m.model, m.obs_ws, q, g);
    if (k == 0) {
      p0 = M * qd;
      reference_integral = JointVector::Zero(n);
      reference_residual = JointVector::Zero(n);
    } else {
      reference_integral += (tau + C.transpose() * qd - g + reference_residual) * dt;
      reference_residual = obs.gain * (M * qd - p0 - reference_integral);
    }
    worst = std::fmax(worst, (obs.residual - reference_residual).cwiseAbs().maxCoeff());
    largest = std::fmax(largest, reference_residual.cwiseAbs().maxCoeff());
  }
  EXPECT_GT(largest, 0.05);   // N m: the torques are not the model's, so r is far from 0
  EXPECT_LT(worst, 1e-10);    // N m: rounding only
}

// damped_wrench against the SVD of J (another factorisation): w = U diag(s / (s^2 + l^2)) V^T r.
TEST(MomentumObserver, DampedWrenchMatchesTheSvdForm) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 60; ++trial) {
    const int n = 6 + trial % 3;
    Jacobian J(6, n);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < n; ++c) J(r, c) = u(rng) * (r < 3 ? 0.3 : 1.0);
    if (trial % 5 == 0 && n > 6) J.col(n - 1).setZero();  // a gripper-like column: rank 6 still
    JointVector residual(n);
    for (int c = 0; c < n; ++c) residual[c] = u(rng);
    const double lambda = trial % 4 == 0 ? 0.0 : (trial % 4 == 1 ? 1e-3 : 0.05);
    const Eigen::MatrixXd Jd = J;
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Jd, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::VectorXd s = svd.singularValues();
    Eigen::VectorXd scaled = svd.matrixV().transpose() * Eigen::VectorXd(residual);
    for (int i = 0; i < s.size(); ++i) scaled[i] *= s[i] / (s[i] * s[i] + lambda * lambda);
    const Eigen::VectorXd expected = svd.matrixU() * scaled;
    const Vec6 w = damped_wrench(J, residual, lambda);
    EXPECT_NEAR((w - expected).norm(), 0.0, 1e-10 * (1.0 + expected.norm())) << trial;
  }
}

TEST(MomentumObserver, UpdateAllocatesNothing) {
  if (!test_support::allocation_counting_active()) GTEST_SKIP() << "sanitizer build owns malloc";
  Master m;
  load_master(m);
  JointVector q = start_pose(m.model.dof), qd = JointVector::Constant(m.model.dof, 0.1), tau = qd;
  MomentumObserver obs;
  observer_reset(obs, m.model, m.obs_ws, q, qd);
  Jacobian J;
  forward_kinematics(m.model, m.ws, q);
  frame_jacobian(m.model, m.ws, m.handle, JacobianFrame::kWorld, J);
  const test_support::AllocationScope scope;
  for (int k = 0; k < 100; ++k) {
    observer_update(obs, m.model, m.obs_ws, q, qd, tau, 1e-3);
    forward_kinematics(m.model, m.ws, q);
    JointVector momentum, coriolis_transpose_qd, gravity;
    observer_terms_from_kinematics(m.model, m.ws, qd, momentum, coriolis_transpose_qd, gravity);
    observer_update_from_terms(obs, momentum, coriolis_transpose_qd, gravity, tau, 1e-3);
    volatile double x = damped_wrench(J, obs.residual, 1e-3)[0];
    (void)x;
  }
  EXPECT_EQ(scope.allocations(), 0u);
}
