// The momentum observer recovers a known external wrench on the right master: its residual is
// a first-order lag of J^T F with time constant 1/K_I, and the damped inverse returns F.
#include <gtest/gtest.h>

#include <cmath>

#include "core/estimation/momentum_observer.h"
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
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
    volatile double x = damped_wrench(J, obs.residual, 1e-3)[0];
    (void)x;
  }
  EXPECT_EQ(scope.allocations(), 0u);
}
