// Master impedance with the position-only fixture (eqs. 1, 7-9), the stiffness filter and its
// passivity bound (Sec. IV-A, footnote 3), the stitch-pose adaptation (eqs. 12-13) and the PSM
// damped-least-squares slave IK with joint limits and the remote-centre depth. Every expected
// number is computed here independently: finite-difference Jacobians and FK differences, the
// closed-form filter solution, a simulated master integrated in the test.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "core/assist/impedance.h"
#include "core/assist/slave_ik.h"
#include "core/assist/stiffness_filter.h"
#include "core/assist/stitch_adaptation.h"
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/urdf_loader.h"
#include "test/support/alloc_counter.h"

using namespace suture;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

struct Arm {
  RobotModel model;
  ModelWorkspace ws;
  int tip = -1;
};

void load_arm(Arm& a, const char* file, const char* tip) {
  LoadError error;
  ASSERT_TRUE(load_urdf(file, &a.model, &error)) << error.message;
  a.tip = find_frame(a.model, tip);
  ASSERT_GE(a.tip, 0);
}

void load_mtm(Arm& a) { load_arm(a, SUTURE_SOURCE_DIR "/config/urdf/mtmr.urdf", "handle"); }
void load_psm(Arm& a) { load_arm(a, SUTURE_SOURCE_DIR "/config/urdf/psm_lnd.urdf", "tool_tip"); }

JointVector mtm_pose() {
  JointVector q(8);
  q << 0.1, 0.3, -0.2, 0.5, -0.4, 0.2, 0.3, 0.2;
  return q;
}

JointVector psm_pose() {
  JointVector q(7);
  q << 0.2, -0.15, 0.12, 0.4, 0.3, -0.2, 0.3;
  return q;
}

Pose fk(Arm& a, const JointVector& q) {
  forward_kinematics(a.model, a.ws, q);
  return frame_pose(a.model, a.ws, a.tip);
}

// Rotation vector of R (log map), independent of the code under test.
Vec3 rotation_vector(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

// Central-difference geometric Jacobian of the tip: [linear; angular] in base axes.
Eigen::MatrixXd fd_jacobian(Arm& a, const JointVector& q, double h = 1e-6) {
  const int n = a.model.dof;
  Eigen::MatrixXd J(6, n);
  for (int i = 0; i < n; ++i) {
    JointVector qp = q, qm = q;
    qp[i] += h;
    qm[i] -= h;
    const Pose Pp = fk(a, qp), Pm = fk(a, qm);
    J.block<3, 1>(0, i) = (Pp.p - Pm.p) / (2 * h);
    J.block<3, 1>(3, i) = rotation_vector(Pp.R * Pm.R.transpose()) / (2 * h);
  }
  return J;
}

// Twist of the tip along a joint velocity, by a central difference of FK.
Vec6 fd_twist(Arm& a, const JointVector& q, const JointVector& qd, double h = 1e-6) {
  const Pose Pp = fk(a, q + h * qd), Pm = fk(a, q - h * qd);
  Vec6 t;
  t.head<3>() = (Pp.p - Pm.p) / (2 * h);
  t.tail<3>() = rotation_vector(Pp.R * Pm.R.transpose()) / (2 * h);
  return t;
}

// lambda_max of (J_p M^-1 J_p^T)^-1 with dense Eigen (the reference for the apparent mass).
double reference_apparent_mass(Arm& a, const JointVector& q) {
  JointMatrix Mj;
  mass_matrix(a.model, a.ws, q, Mj);
  const Eigen::MatrixXd M = Mj;
  const Eigen::MatrixXd Jp = fd_jacobian(a, q).topRows(3);
  const Eigen::Matrix3d Lambda = (Jp * M.inverse() * Jp.transpose()).inverse();
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(Lambda).eigenvalues().maxCoeff();
}

ImpedanceParams quiet_params() {
  ImpedanceParams p;
  p.fixture_damping = 5.0;
  p.damping = 0.7;
  p.filter_stiffness = true;  // the reference's stiffness is k_d, filtered by the controller
  return p;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Stiffness filter
// ---------------------------------------------------------------------------------------------

TEST(StiffnessFilter, MatchesTheClosedFormForAnyStepSequence) {
  StiffnessFilter f;
  f.params.gain = 2.5;
  f.params.k_min = 40.0;
  stiffness_filter_reset(f);
  const double kd = 300.0, k0 = 40.0, Kp = 2.5;
  const double steps[] = {0.005, 0.001, 0.013, 0.0002, 0.05};
  double t = 0.0;
  double worst = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const double dt = steps[i % 5];
    stiffness_filter_step(f, kd, dt);
    t += dt;
    const double k_exact = kd + (k0 - kd) * std::exp(-Kp * t);
    worst = std::fmax(worst, std::fabs(f.k - k_exact));
    ASSERT_NEAR(f.k_dot, Kp * (kd - k_exact), 1e-9);
    ASSERT_NEAR(f.alpha, Kp * (kd - k_exact) / (2 * k_exact), 1e-9);
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_NEAR(f.k, kd, 1e-6);  // after 40 s
  // The peak is the value at engagement: K_p (k_d - k_min) / (2 k_min).
  EXPECT_NEAR(f.alpha_peak, Kp * (kd - k0) / (2 * k0), 1e-12);
}

TEST(StiffnessFilter, LowersToExtractionAndDisengagesOnZero) {
  StiffnessFilter f;
  stiffness_filter_reset(f);
  for (int i = 0; i < 4000; ++i) stiffness_filter_step(f, stiffness_for_phase(f.params, StitchPhase::kInsertion), 0.005);
  EXPECT_NEAR(f.k, 300.0, 1e-6);
  const double peak = f.alpha_peak;
  const double kd = stiffness_for_phase(f.params, StitchPhase::kExtraction);
  EXPECT_EQ(kd, 150.0);
  stiffness_filter_step(f, kd, 0.005);
  const double k_exact = 150.0 + 150.0 * std::exp(-f.params.gain * 0.005);
  EXPECT_NEAR(f.k, k_exact, 1e-9);
  EXPECT_LT(f.k_dot, 0.0);
  EXPECT_LT(f.alpha, 0.0);             // lowering the stiffness needs no damping
  EXPECT_DOUBLE_EQ(f.alpha_peak, peak);
  stiffness_filter_step(f, 0.0, 0.005);
  EXPECT_FALSE(f.engaged);
  EXPECT_EQ(f.k, 0.0);
  EXPECT_EQ(f.alpha_peak, 0.0);
  // Re-engaging starts again from k_min, never from zero.
  stiffness_filter_step(f, 300.0, 0.0);
  EXPECT_EQ(f.k, f.params.k_min);
  EXPECT_TRUE(std::isfinite(f.alpha));
}

// ---------------------------------------------------------------------------------------------
// Master impedance
// ---------------------------------------------------------------------------------------------

TEST(MasterImpedance, FixtureForceIsAPositionOnlySpringDamperMappedByJTranspose) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ImpedanceParams params = quiet_params();
  ASSERT_TRUE(impedance_init(c, m.model, params, Pose::identity()));
  const JointVector q = mtm_pose();
  JointVector qd(8);
  qd << 0.05, -0.04, 0.03, 0.2, -0.1, 0.15, 0.3, 0.5;
  const Pose x = fk(m, q);

  ImpedanceReference ref;
  ref.pose.p = x.p + Vec3(0.004, -0.003, 0.002);
  ref.pose.R = Eigen::AngleAxisd(0.6, Vec3(1, 2, 3).normalized()).toRotationMatrix() * x.R;
  ref.twist << 0.01, 0.02, -0.01, 0.5, -0.2, 0.1;
  ref.stiffness = 300.0;
  ImpedanceOutput out;
  impedance_step(c, m.model, m.ws, q, qd, ref, 0.001, out);

  const Eigen::MatrixXd J = fd_jacobian(m, q);
  const Vec6 twist = J * qd;
  const double k = 300.0 + (params.stiffness.k_min - 300.0) * std::exp(-params.stiffness.gain * 0.001);
  const double alpha = params.stiffness.gain * (300.0 - params.stiffness.k_min) / (2 * params.stiffness.k_min);
  const double mass = reference_apparent_mass(m, q);
  const double d_vf = std::max(params.fixture_damping, params.passivity_margin * alpha * mass);
  const Vec3 f_expected = -k * (x.p - ref.pose.p) - (params.damping + d_vf) * (twist.head<3>() - ref.twist.head<3>());

  EXPECT_NEAR(out.k, k, 1e-9);
  EXPECT_NEAR(out.apparent_mass, mass, 1e-6 * mass);
  EXPECT_NEAR(out.fixture_damping, d_vf, 1e-6 * d_vf);
  EXPECT_NEAR((out.wrench.head<3>() - f_expected).norm(), 0.0, 1e-6);
  EXPECT_EQ(out.wrench.tail<3>().norm(), 0.0);  // orientation free
  EXPECT_EQ(out.saturated_joints, 0);

  JointVector g;
  gravity_torques(m.model, m.ws, q, g);
  Vec6 f6;
  f6 << f_expected, Vec3::Zero();
  const Eigen::VectorXd jt_f = J.transpose() * f6;
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(out.tau[i] - g[i], jt_f[i], 1e-6) << "joint " << i;
  EXPECT_EQ(out.tau[7], 0.0);  // the gripper is not driven
}

TEST(MasterImpedance, OrientationErrorAloneGivesNoTorque) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ASSERT_TRUE(impedance_init(c, m.model, quiet_params(), Pose::identity()));
  const JointVector q = mtm_pose(), qd = JointVector::Zero(8);
  ImpedanceReference ref;
  ref.pose = fk(m, q);
  ref.pose.R = Eigen::AngleAxisd(1.2, Vec3(0.3, -1, 0.5).normalized()).toRotationMatrix() * ref.pose.R;
  ref.twist.tail<3>() = Vec3(1.0, -2.0, 0.5);  // a reference angular velocity is ignored too
  ref.stiffness = 300.0;
  ImpedanceOutput out;
  JointVector g;
  for (int i = 0; i < 50; ++i) impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
  gravity_torques(m.model, m.ws, q, g);
  EXPECT_GT(out.k, 150.0);  // 0.25 s into the ramp
  EXPECT_LT(out.wrench.norm(), 1e-12);
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(out.tau[i], g[i], 1e-12);
}

TEST(MasterImpedance, OrientationDampingOpposesTheAngularVelocityOnly) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ImpedanceParams p = quiet_params();
  p.orientation_damping = 0.01;
  ASSERT_TRUE(impedance_init(c, m.model, p, Pose::identity()));
  const JointVector q = mtm_pose();
  JointVector qd = JointVector::Zero(8);
  qd[4] = 0.7;  // a wrist joint: the handle turns in place (its origin is on the wrist axes)
  ImpedanceReference ref;
  ref.pose = fk(m, q);
  ref.stiffness = 300.0;
  ImpedanceOutput out;
  impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
  const Eigen::MatrixXd J = fd_jacobian(m, q);
  const Vec6 twist = J * qd;
  EXPECT_NEAR(twist.head<3>().norm(), 0.0, 1e-8);
  EXPECT_NEAR((out.wrench.tail<3>() + 0.01 * twist.tail<3>()).norm(), 0.0, 1e-8);
}

TEST(MasterImpedance, HeldMasterSettlesAtReferencePlusForceOverStiffness) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ASSERT_TRUE(impedance_init(c, m.model, quiet_params(), Pose::identity()));
  const int n = m.model.dof;
  JointVector q = mtm_pose(), qd = JointVector::Zero(n), qdd;
  ImpedanceReference ref;
  ref.pose = fk(m, q);
  ref.stiffness = 300.0;
  const Vec3 hand(1.0, -0.8, 1.2);  // N, constant, at the handle
  Vec6 hand_wrench;
  hand_wrench << hand, Vec3::Zero();

  // The plant: forward dynamics with substeps and a joint viscous friction proportional to each
  // joint's inertia (stable for the light wrist joints); it does not change the equilibrium.
  JointMatrix M0;
  mass_matrix(m.model, m.ws, q, M0);
  const double control_dt = 1e-3;
  const int substeps = 10;
  const double h = control_dt / substeps;
  ImpedanceOutput out;
  Jacobian J;
  uint64_t violations_before = c.passivity_violations;
  for (int tick = 0; tick < 7000; ++tick) {
    impedance_step(c, m.model, m.ws, q, qd, ref, control_dt, out);
    ASSERT_EQ(out.saturated_joints, 0);
    ASSERT_TRUE(out.passivity_ok);
    for (int s = 0; s < substeps; ++s) {
      forward_kinematics(m.model, m.ws, q);
      frame_jacobian(m.model, m.ws, m.tip, JacobianFrame::kWorld, J);
      JointVector tau = out.tau + J.transpose() * hand_wrench;
      for (int i = 0; i < n; ++i) tau[i] -= 5.0 * M0(i, i) * qd[i];
      forward_dynamics(m.model, m.ws, q, qd, tau, qdd);
      qd += qdd * h;
      q += qd * h;
    }
  }
  EXPECT_EQ(c.passivity_violations, violations_before);
  const Vec3 expected = ref.pose.p + hand / out.k;
  const Vec3 reached = fk(m, q).p;
  EXPECT_NEAR(out.k, 300.0, 1e-3);
  EXPECT_NEAR((reached - expected).norm(), 0.0, 2e-6) << (reached - ref.pose.p).transpose();
  EXPECT_NEAR((reached - ref.pose.p).norm(), hand.norm() / 300.0, 1e-5);
  EXPECT_LT(qd.head<3>().norm(), 1e-4);
}

TEST(MasterImpedance, FixtureOffIgnoresTheReference) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ASSERT_TRUE(impedance_init(c, m.model, quiet_params(), Pose::identity()));
  const JointVector q = mtm_pose(), qd = JointVector::Zero(8);
  ImpedanceReference ref;  // identity pose: far away, must not pull
  ref.stiffness = 0.0;
  ImpedanceOutput out;
  impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
  JointVector g;
  gravity_torques(m.model, m.ws, q, g);
  EXPECT_FALSE(out.fixture_active);
  EXPECT_EQ(out.fixture_damping, 0.0);
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(out.tau[i], g[i], 1e-12);
}

TEST(MasterImpedance, ReferenceInWorldIsMappedIntoTheMasterBase) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  Pose base;
  base.R = Eigen::AngleAxisd(0.8, Vec3(0, 0, 1)).toRotationMatrix();
  base.p = Vec3(0.1, -0.2, 0.9);
  ASSERT_TRUE(impedance_init(c, m.model, quiet_params(), base));
  const JointVector q = mtm_pose(), qd = JointVector::Zero(8);
  const Pose x_base = fk(m, q);
  const Vec3 offset_base(0.003, 0.001, -0.002);
  ImpedanceReference ref;
  ref.pose.p = base * (x_base.p + offset_base);  // world
  ref.stiffness = 300.0;
  ImpedanceOutput out;
  impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
  EXPECT_NEAR((out.position_error - offset_base).norm(), 0.0, 1e-12);
  EXPECT_NEAR((out.wrench.head<3>() - out.k * offset_base).norm(), 0.0, 1e-9);
}

TEST(MasterImpedance, EffortsAreClampedToTheUrdfLimits) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ASSERT_TRUE(impedance_init(c, m.model, quiet_params(), Pose::identity()));
  const JointVector q = mtm_pose(), qd = JointVector::Zero(8);
  ImpedanceReference ref;
  ref.pose.p = fk(m, q).p + Vec3(0.3, 0.3, -0.3);  // 300 N/m x 0.5 m: beyond every limit
  ref.stiffness = 300.0;
  ImpedanceOutput out;
  for (int i = 0; i < 2000; ++i) impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
  EXPECT_GT(out.saturated_joints, 0);
  EXPECT_GT(c.saturated_ticks, 0u);
  for (int i = 0; i < 8; ++i) EXPECT_LE(std::fabs(out.tau[i]), m.model.effort_max[i] + 1e-12);
  EXPECT_EQ(out.tau[7], 0.0);
}

// ---------------------------------------------------------------------------------------------
// Passivity bound
// ---------------------------------------------------------------------------------------------

TEST(Passivity, BoundMatchesTheFormulaAndIsEnforced) {
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ImpedanceParams p = quiet_params();
  p.stiffness.gain = 3.0;
  p.stiffness.k_min = 50.0;
  p.passivity_margin = 1.5;
  ASSERT_TRUE(impedance_init(c, m.model, p, Pose::identity()));
  const JointVector q = mtm_pose(), qd = JointVector::Zero(8);
  ImpedanceReference ref;
  ref.pose = fk(m, q);
  ref.stiffness = 300.0;
  ImpedanceOutput out;
  impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
  const double alpha = 3.0 * (300.0 - 50.0) / (2 * 50.0);  // K_p (k_d - k0) / (2 k0)
  const double mass = reference_apparent_mass(m, q);
  EXPECT_NEAR(out.alpha, alpha, 1e-12);
  EXPECT_NEAR(out.required_damping, alpha * mass, 1e-6 * alpha * mass);
  EXPECT_NEAR(out.fixture_damping, 1.5 * alpha * mass, 1e-6 * alpha * mass);
  EXPECT_TRUE(out.passivity_ok);
  EXPECT_EQ(passivity_required_damping(alpha, mass), alpha * mass);
  EXPECT_TRUE(passivity_satisfied(alpha * mass * 1.001, alpha, mass));
  EXPECT_FALSE(passivity_satisfied(alpha * mass * 0.999, alpha, mass));
  EXPECT_TRUE(passivity_satisfied(0.0, -1.0, mass));
  // The instantaneous alpha falls with k; the held peak does not.
  for (int i = 0; i < 400; ++i) impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
  EXPECT_NEAR(out.alpha, alpha, 1e-12);
  EXPECT_LT(c.stiffness.alpha, 0.01 * alpha);
  EXPECT_EQ(c.passivity_violations, 0u);
}

TEST(Passivity, ExternalFilterThroughThePairCommand) {
  // The loop's filter makes k; the paradigm passes it through PairCommand::fixture_stiffness.
  Arm m;
  load_mtm(m);
  ImpedanceController c;
  ImpedanceParams p;  // filter_stiffness = false: the default wiring
  ASSERT_TRUE(impedance_init(c, m.model, p, Pose::identity()));
  StiffnessFilter f;
  f.params = p.stiffness;
  stiffness_filter_reset(f);
  const JointVector q = mtm_pose(), qd = JointVector::Zero(8);
  PairCommand cmd;
  cmd.master_reference = fk(m, q);
  ImpedanceOutput out;
  const double dt = 0.005;
  const double alpha = p.stiffness.gain * (300.0 - p.stiffness.k_min) / (2 * p.stiffness.k_min);
  const double mass = reference_apparent_mass(m, q);
  for (int i = 0; i < 300; ++i) {
    cmd.fixture_stiffness = stiffness_filter_step(f, 300.0, dt);
    impedance_step(c, m.model, m.ws, q, qd, impedance_reference(cmd, &f), dt, out);
    ASSERT_EQ(out.k, f.k);
    ASSERT_NEAR(out.alpha, alpha, 1e-12);
    ASSERT_NEAR(out.fixture_damping, p.passivity_margin * alpha * mass, 1e-6 * alpha * mass);
    ASSERT_TRUE(out.passivity_ok);
  }
  // A stiffness that jumps without a reported rate is seen from successive k and flagged:
  // 150 -> 300 N/m in one 5 ms tick is alpha = 150 / 0.005 / 600 = 50 1/s.
  ImpedanceController raw;
  ASSERT_TRUE(impedance_init(raw, m.model, p, Pose::identity()));
  ImpedanceReference ref;
  ref.pose = cmd.master_reference;
  ref.stiffness = 150.0;
  for (int i = 0; i < 5; ++i) impedance_step(raw, m.model, m.ws, q, qd, ref, dt, out);
  EXPECT_TRUE(out.passivity_ok);
  EXPECT_EQ(raw.passivity_violations, 0u);
  ref.stiffness = 300.0;
  impedance_step(raw, m.model, m.ws, q, qd, ref, dt, out);
  EXPECT_NEAR(out.alpha, 150.0 / dt / 600.0, 1e-9);
  EXPECT_EQ(out.fixture_damping, p.fixture_damping_max);
  EXPECT_FALSE(out.passivity_ok);
  EXPECT_EQ(raw.passivity_violations, 1u);
}

TEST(Passivity, TooSmallFixtureDampingIsFlaggedAndCounted) {
  Arm m;
  load_mtm(m);
  for (int variant = 0; variant < 2; ++variant) {
    ImpedanceController c;
    ImpedanceParams p = quiet_params();
    p.fixture_damping = 1.0;
    if (variant == 0) {
      p.enforce_passivity = false;  // check only
    } else {
      p.fixture_damping_max = 2.0;  // enforcing, but capped below the bound
    }
    ASSERT_TRUE(impedance_init(c, m.model, p, Pose::identity()));
    const JointVector q = mtm_pose(), qd = JointVector::Zero(8);
    ImpedanceReference ref;
    ref.pose = fk(m, q);
    ref.stiffness = 300.0;
    ImpedanceOutput out;
    for (int i = 0; i < 10; ++i) impedance_step(c, m.model, m.ws, q, qd, ref, 0.005, out);
    EXPECT_FALSE(out.passivity_ok) << variant;
    EXPECT_EQ(c.passivity_violations, 10u) << variant;
    EXPECT_LT(out.fixture_damping, out.alpha * out.apparent_mass);
    EXPECT_EQ(out.fixture_damping, variant == 0 ? 1.0 : 2.0);
  }
}

// ---------------------------------------------------------------------------------------------
// Stitch pose adaptation
// ---------------------------------------------------------------------------------------------

TEST(StitchAdaptation, PositionModeMovesAgainstTheForceAboveTheThresholdOnly) {
  StitchAdaptation a;
  a.params.position_step = Vec3(1e-3, 0.8e-3, 0.5e-3);
  stitch_adaptation_reset(a);
  ASSERT_TRUE(a.position_mode);
  const Vec3 f(3.0, -2.5, 1.5);  // f_z under rho_m = 2 N
  const double dt = 0.005;
  const int ticks = 200;  // 1 s
  for (int i = 0; i < ticks; ++i) stitch_adaptation_step(a, f, false, dt);
  const Vec3 expected = -Vec3(1e-3 * 3.0, 0.8e-3 * -2.5, 0.0) * (ticks * dt);  // 3.6 mm: inside the 5 mm limit
  EXPECT_FALSE(a.translation_limited);
  EXPECT_NEAR((a.correction.p - expected).norm(), 0.0, 1e-12);
  EXPECT_NEAR((a.correction.R - Mat3::Identity()).norm(), 0.0, 1e-15);

  StitchAdaptation b;
  stitch_adaptation_reset(b);
  for (int i = 0; i < ticks; ++i) stitch_adaptation_step(b, Vec3(1.99, -1.99, 1.9), false, dt);
  EXPECT_EQ(b.correction.p.norm(), 0.0);
  b.params.soft_dead_zone = true;
  stitch_adaptation_step(b, Vec3(3.0, -2.5, 0.0), false, 1.0);
  EXPECT_NEAR((b.correction.p - Vec3(-1e-3 * 1.0, 1e-3 * 0.5, 0.0)).norm(), 0.0, 1e-15);
}

TEST(StitchAdaptation, OrientationModeTurnsAboutXsAndZs) {
  StitchAdaptation a;
  a.params.rotation_step_x = 0.03;
  a.params.rotation_step_z = 0.01;
  stitch_adaptation_reset(a);
  stitch_adaptation_step(a, Vec3::Zero(), false, 0.005);
  stitch_adaptation_step(a, Vec3::Zero(), true, 0.005);  // rising edge: gamma = 0
  ASSERT_FALSE(a.position_mode);
  const double dt = 0.005, T = 0.5;
  // f_x alone: about x_s by -dPhi1 f_x t. f_y never turns the frame.
  for (int i = 0; i < 100; ++i) stitch_adaptation_step(a, Vec3(4.0, 5.0, 0.0), true, dt);
  Mat3 expected = Eigen::AngleAxisd(-0.03 * 4.0 * T, Vec3::UnitX()).toRotationMatrix();
  EXPECT_NEAR((a.correction.R - expected).norm(), 0.0, 1e-12);
  EXPECT_EQ(a.correction.p.norm(), 0.0);
  // Then f_z alone: about z_s (the current stitch frame's axis) by -dPhi3 f_z t.
  for (int i = 0; i < 100; ++i) stitch_adaptation_step(a, Vec3(0.0, 0.0, -6.0), true, dt);
  expected = Eigen::AngleAxisd(0.01 * 6.0 * T, Vec3::UnitZ()).toRotationMatrix() * expected;
  EXPECT_NEAR((a.correction.R - expected).norm(), 0.0, 1e-12);
  // Both at once: a constant angular velocity (-dPhi1 f_x, 0, -dPhi3 f_z).
  StitchAdaptation b = a;
  stitch_adaptation_reset(b);
  b.position_mode = false;
  for (int i = 0; i < 100; ++i) stitch_adaptation_step(b, Vec3(3.0, -9.0, 4.0), false, dt);
  const Vec3 w(-0.03 * 3.0, 0.0, -0.01 * 4.0);
  const Mat3 expected_b = Eigen::AngleAxisd(w.norm() * T, w.normalized()).toRotationMatrix();
  EXPECT_NEAR((b.correction.R - expected_b).norm(), 0.0, 1e-12);
  EXPECT_NEAR((b.velocity.tail<3>() - w).norm(), 0.0, 1e-15);
}

TEST(StitchAdaptation, CameraPedalTogglesOnItsRisingEdgeOnly) {
  StitchAdaptation a;
  stitch_adaptation_reset(a);
  stitch_adaptation_step(a, Vec3::Zero(), true, 0.005);  // held at the start: latched, no toggle
  EXPECT_TRUE(a.position_mode);
  for (int i = 0; i < 10; ++i) stitch_adaptation_step(a, Vec3::Zero(), true, 0.005);
  EXPECT_TRUE(a.position_mode);
  stitch_adaptation_step(a, Vec3::Zero(), false, 0.005);
  EXPECT_TRUE(a.position_mode);  // falling edge: nothing
  stitch_adaptation_step(a, Vec3::Zero(), true, 0.005);
  EXPECT_FALSE(a.position_mode);
  for (int i = 0; i < 10; ++i) stitch_adaptation_step(a, Vec3::Zero(), true, 0.005);
  EXPECT_FALSE(a.position_mode);
  stitch_adaptation_step(a, Vec3::Zero(), false, 0.005);
  stitch_adaptation_step(a, Vec3::Zero(), true, 0.005, false);  // tracked even when not adapting
  EXPECT_TRUE(a.position_mode);
  EXPECT_EQ(a.toggles, 2u);
}

TEST(StitchAdaptation, TotalCorrectionIsLimited) {
  StitchAdaptation a;
  stitch_adaptation_reset(a);
  for (int i = 0; i < 4000; ++i) stitch_adaptation_step(a, Vec3(10.0, -10.0, 10.0), false, 0.005);
  EXPECT_NEAR(a.correction.p.norm(), 0.005, 1e-12);
  EXPECT_NEAR((a.correction.p.normalized() - Vec3(-1, 1, -1).normalized()).norm(), 0.0, 1e-9);
  EXPECT_TRUE(a.translation_limited);
  stitch_adaptation_step(a, Vec3::Zero(), true, 0.005);
  for (int i = 0; i < 4000; ++i) stitch_adaptation_step(a, Vec3(10.0, 0.0, 10.0), true, 0.005);
  EXPECT_NEAR(Eigen::AngleAxisd(a.correction.R).angle(), 10.0 * kDeg, 1e-9);
  EXPECT_TRUE(a.rotation_limited);
  EXPECT_NEAR(a.correction.p.norm(), 0.005, 1e-12);  // unchanged in orientation mode
}

TEST(StitchAdaptation, AdaptedFrameComposesWithTheStitchFrame) {
  StitchAdaptation a;
  stitch_adaptation_reset(a);
  Pose stitch;
  stitch.R = Eigen::AngleAxisd(0.7, Vec3(1, -1, 0.3).normalized()).toRotationMatrix();
  stitch.p = Vec3(0.01, 0.02, -0.1);
  const Vec3 f_world(0.0, 5.0, 0.0);
  const Vec3 f_s = force_in_stitch_frame(stitch, f_world);
  EXPECT_NEAR((stitch.R * f_s - f_world).norm(), 0.0, 1e-15);
  stitch_adaptation_step(a, Vec3(4.0, 0.0, 0.0), false, 0.25);
  const Pose adapted = stitch_adaptation_apply(a, stitch);
  // -dp f t along x_s, in the world.
  EXPECT_NEAR((adapted.p - (stitch.p - 1e-3 * 4.0 * 0.25 * stitch.R.col(0))).norm(), 0.0, 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Slave IK
// ---------------------------------------------------------------------------------------------

TEST(SlaveIk, RemoteCentreThresholdFollowsFromTheKinematics) {
  Arm s;
  load_psm(s);
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, SlaveIkParams{}));
  // DH (dvrk-facts): insertion d = q2 - 0.4318, then the tool's d = 0.4162 to the wrist axis.
  EXPECT_NEAR(ik.shaft_offset, -0.4318 + 0.4162, 1e-12);
  EXPECT_NEAR(ik.insertion_min, 0.047 + 0.4318 - 0.4162, 1e-12);
}

TEST(SlaveIk, JointVelocitiesReproduceTheDesiredTwist) {
  Arm s;
  load_psm(s);
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, SlaveIkParams{}));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    JointVector q(7);
    q << 0.8 * u(rng), 0.6 * u(rng), 0.14 + 0.06 * u(rng), 3.0 * u(rng), 1.0 * u(rng), 1.0 * u(rng), 0.3;
    Vec6 twist;
    twist << 0.01 * u(rng), 0.01 * u(rng), 0.01 * u(rng), 0.2 * u(rng), 0.2 * u(rng), 0.2 * u(rng);
    slave_ik_reset(ik, q);
    SlaveIkOutput out;
    slave_ik_step(ik, s.model, s.ws, q, twist, 0.0, 0.001, out);
    ASSERT_FALSE(out.refused_below_depth);
    ASSERT_EQ(out.limited_joints, 0);
    ASSERT_EQ(out.velocity_scale, 1.0);
    EXPECT_EQ(out.damping, 0.0);
    const Vec6 fd = fd_twist(s, q, out.velocity);
    EXPECT_NEAR((fd.head<3>() - twist.head<3>()).norm(), 0.0, 1e-8) << trial;
    EXPECT_NEAR((fd.tail<3>() - twist.tail<3>()).norm(), 0.0, 1e-7) << trial;
    EXPECT_NEAR(out.velocity[6], 0.0, 0.0);
    for (int i = 0; i < 7; ++i) EXPECT_NEAR(out.setpoint[i], q[i] + out.velocity[i] * 0.001, 1e-15);
  }
}

TEST(SlaveIk, IntegratedSetpointFollowsAConstantTwist) {
  Arm s;
  load_psm(s);
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, SlaveIkParams{}));
  const JointVector q0 = psm_pose();
  slave_ik_reset(ik, q0);
  const Pose start = fk(s, q0);
  Vec6 twist;
  twist << 0.01, -0.005, 0.008, 0.2, -0.1, 0.3;  // m/s, rad/s, base frame
  const double dt = 0.001;
  const int ticks = 300;
  SlaveIkOutput out;
  JointVector q = q0;
  for (int i = 0; i < ticks; ++i) {
    slave_ik_step(ik, s.model, s.ws, q, twist, 0.0, dt, out);
    q = out.setpoint;  // an ideal position-mode arm
  }
  const Pose end = fk(s, q);
  const double T = ticks * dt;
  // A constant twist of the tip origin: p = p0 + v T, R = exp(omega T) R0.
  EXPECT_NEAR((end.p - (start.p + twist.head<3>() * T)).norm(), 0.0, 2e-6);
  const Mat3 R_expected = Eigen::AngleAxisd(twist.tail<3>().norm() * T, twist.tail<3>().normalized()) * start.R;
  EXPECT_NEAR(rotation_vector(end.R * R_expected.transpose()).norm(), 0.0, 2e-5);
}

TEST(SlaveIk, VelocityLimitsScaleTheWholeMotion) {
  Arm s;
  load_psm(s);
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, SlaveIkParams{}));
  const JointVector q = psm_pose();
  slave_ik_reset(ik, q);
  Vec6 twist;
  twist << 0.5, -0.3, 0.4, 8.0, -5.0, 6.0;  // far beyond the limits
  SlaveIkOutput out;
  slave_ik_step(ik, s.model, s.ws, q, twist, 50.0, 0.001, out);
  EXPECT_LT(out.velocity_scale, 1.0);
  for (int i = 0; i < 7; ++i) EXPECT_LE(std::fabs(out.velocity[i]), s.model.velocity_max[i] * (1 + 1e-12)) << i;
  // Same direction: the achieved twist is the desired one scaled.
  EXPECT_NEAR((out.achieved_twist - out.velocity_scale * twist).norm(), 0.0, 1e-9);
  EXPECT_NEAR(out.velocity[6], s.model.velocity_max[6], 1e-12);  // the jaw rate is limited too
}

TEST(SlaveIk, PositionLimitsSlowDownAndAreNeverPassed) {
  Arm s;
  load_psm(s);
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, SlaveIkParams{}));
  JointVector q = psm_pose();
  q[4] = 1.2;  // wrist pitch, limit 1.396
  slave_ik_reset(ik, q);
  const double dt = 0.005;
  SlaveIkOutput out;
  double last_speed = 1e9;
  bool slowed = false;
  for (int i = 0; i < 400; ++i) {
    // The twist that joint 4 alone would make at 3 rad/s (recomputed at the current pose).
    Eigen::MatrixXd J = fd_jacobian(s, q);
    const Vec6 twist = J.col(4) * 3.0;
    slave_ik_step(ik, s.model, s.ws, q, twist, 0.0, dt, out);
    ASSERT_LE(out.setpoint[4], s.model.position_max[4]);
    for (int j = 0; j < 6; ++j) {
      ASSERT_LE(out.setpoint[j], s.model.position_max[j]);
      ASSERT_GE(out.setpoint[j], s.model.position_min[j]);
    }
    if (s.model.position_max[4] - q[4] < 0.1) {
      EXPECT_LE(out.velocity[4], last_speed + 1e-9);
      if (out.velocity[4] < s.model.velocity_max[4] - 1e-9) slowed = true;
    }
    last_speed = out.velocity[4];
    q = out.setpoint;
  }
  EXPECT_TRUE(slowed);
  EXPECT_NEAR(q[4], s.model.position_max[4], 1e-3);
  EXPECT_TRUE(out.limited_joints & (1u << 4));
  EXPECT_GT(ik.limited_ticks, 0u);
}

TEST(SlaveIk, RefusesCartesianControlTooCloseToTheRemoteCentre) {
  Arm s;
  load_psm(s);
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, SlaveIkParams{}));
  const double q2_min = 0.047 + 0.4318 - 0.4162;
  Vec6 twist;
  twist << 0.0, 0.01, 0.0, 0.0, 0.0, 0.1;
  // Below the safe depth: nothing moves, the setpoint follows the measurement.
  JointVector q = psm_pose();
  q[2] = q2_min - 0.002;
  slave_ik_reset(ik, q);
  SlaveIkOutput out;
  slave_ik_step(ik, s.model, s.ws, q, twist, 0.0, 0.001, out);
  EXPECT_TRUE(out.refused_below_depth);
  EXPECT_EQ(out.velocity.norm(), 0.0);
  EXPECT_EQ(out.setpoint, q);
  EXPECT_EQ(ik.refused_ticks, 1u);

  // Above it: a retraction along the shaft is slowed and stopped at q2_min.
  q[2] = q2_min + 0.006;
  slave_ik_reset(ik, q);
  forward_kinematics(s.model, s.ws, q);
  const Vec3 shaft = s.ws.body_pose[2].R * s.model.axis[2];
  Vec6 retract;
  retract << -0.02 * shaft, Vec3::Zero();
  bool limited = false;
  for (int i = 0; i < 500; ++i) {
    slave_ik_step(ik, s.model, s.ws, q, retract, 0.0, 0.005, out);
    ASSERT_GE(out.setpoint[2], q2_min - 1e-12);
    ASSERT_FALSE(out.refused_below_depth);
    limited = limited || out.rcm_limited;
    q = out.setpoint;
  }
  EXPECT_TRUE(limited);
  EXPECT_GT(ik.rcm_limited_ticks, 0u);
  EXPECT_NEAR(q[2], q2_min, 1e-4);
  EXPECT_NEAR(out.shaft_depth, 0.047, 1e-4);
  EXPECT_GE(out.tip_depth, out.shaft_depth);  // the tip is never behind the shaft end
  // Moving deeper again is allowed.
  slave_ik_step(ik, s.model, s.ws, q, -retract, 0.0, 0.005, out);
  EXPECT_GT(out.velocity[2], 0.0);
  EXPECT_FALSE(out.rcm_limited);
}

TEST(SlaveIk, DampingGrowsNearTheSingularity) {
  Arm s;
  load_psm(s);
  SlaveIkParams p;
  p.enforce_rcm_depth = false;  // to reach the remote-centre singularity (q2 = 0.0156: tip at the RCM)
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, p));
  double last_w = 1e9, last_lambda = -1.0;
  for (double q2 : {0.15, 0.06, 0.03, 0.02, 0.017}) {
    JointVector q = psm_pose();
    q[2] = q2;
    slave_ik_reset(ik, q);
    SlaveIkOutput out;
    Vec6 twist;
    twist << 0.001, 0.0, 0.0, 0.0, 0.0, 0.0;
    slave_ik_step(ik, s.model, s.ws, q, twist, 0.0, 0.001, out);
    EXPECT_LT(out.manipulability, last_w);
    EXPECT_GE(out.damping, last_lambda);
    EXPECT_TRUE(out.velocity.allFinite());
    last_w = out.manipulability;
    last_lambda = out.damping;
  }
  EXPECT_GT(last_lambda, 0.5 * p.max_damping);
  EXPECT_EQ(slave_ik_damping(p, 2.0 * p.manipulability_threshold), 0.0);
  EXPECT_NEAR(slave_ik_damping(p, 0.0), p.max_damping, 1e-15);
  EXPECT_NEAR(slave_ik_damping(p, 0.5 * p.manipulability_threshold), 0.5 * p.max_damping, 1e-15);
}

TEST(SlaveIk, WorldTwistIsRotatedIntoTheBase) {
  Pose base;
  base.R = Eigen::AngleAxisd(0.9, Vec3(0.2, 1, -0.4).normalized()).toRotationMatrix();
  base.p = Vec3(1, 2, 3);
  Vec6 tw;
  tw << 0.1, 0.2, 0.3, -0.4, 0.5, 0.6;
  const Vec6 tb = twist_world_to_base(base, tw);
  EXPECT_NEAR((base.R * tb.head<3>() - tw.head<3>()).norm(), 0.0, 1e-15);
  EXPECT_NEAR((base.R * tb.tail<3>() - tw.tail<3>()).norm(), 0.0, 1e-15);
}

// ---------------------------------------------------------------------------------------------
// No allocation on the tick path
// ---------------------------------------------------------------------------------------------

TEST(AssistTickPath, AllocatesNothing) {
  if (!test_support::allocation_counting_active()) GTEST_SKIP() << "sanitizer build owns malloc";
  Arm m, s;
  load_mtm(m);
  load_psm(s);
  ImpedanceController c;
  ASSERT_TRUE(impedance_init(c, m.model, quiet_params(), Pose::identity()));
  SlaveIk ik;
  ASSERT_TRUE(slave_ik_init(ik, s.model, s.ws, SlaveIkParams{}));
  StitchAdaptation a;
  stitch_adaptation_reset(a);
  StiffnessFilter f;
  stiffness_filter_reset(f);

  const JointVector qm = mtm_pose(), qdm = JointVector::Constant(8, 0.1);
  JointVector qs = psm_pose();
  qs[4] = 1.3;  // near a limit, so the re-solve path runs too
  slave_ik_reset(ik, qs);
  ImpedanceReference ref;
  ref.pose.p = Vec3(0.0, -0.4, -0.05);
  ref.stiffness = 300.0;
  ImpedanceOutput iout;
  SlaveIkOutput sout;
  const Vec6 twist = fd_jacobian(s, qs).col(4) * 5.0;  // drives the wrist pitch into its limit
  PairCommand cmd;
  cmd.fixture_stiffness = 150.0;

  test_support::AllocationScope scope;
  for (int i = 0; i < 20; ++i) {
    impedance_step(c, m.model, m.ws, qm, qdm, ref, 0.005, iout);
    impedance_step(c, m.model, m.ws, qm, qdm, impedance_reference(cmd), 0.005, iout);
    slave_ik_step(ik, s.model, s.ws, qs, twist, 0.5, 0.005, sout);
    stitch_adaptation_step(a, Vec3(3.0, -4.0, 5.0), (i % 4) == 0, 0.005);
    const Pose adapted = stitch_adaptation_apply(a, Pose::identity());
    (void)adapted;
    stiffness_filter_step(f, 300.0, 0.005);
  }
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_GT(ik.limited_ticks, 0u);  // the re-solve path ran
}
