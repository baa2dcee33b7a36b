// Every model algorithm checked against an independent computation: finite differences of FK,
// the energy of the chain, and the algebraic identities of the equation of motion.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <random>

#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/urdf_loader.h"
#include "test/support/alloc_counter.h"
#include "test/support/random_chain.h"

using namespace suture;

namespace {

struct Chain {
  RobotModel model;
  ModelWorkspace ws;
  int tip = -1;
};

void load_chain(Chain& c, const test_support::RandomChainOptions& options) {
  const std::string path = test_support::write_temp_file("chain.urdf", test_support::random_chain_urdf(options));
  LoadError error;
  ASSERT_TRUE(load_urdf(path.c_str(), &c.model, &error)) << error.message;
  c.tip = find_frame(c.model, "tip");
  ASSERT_GE(c.tip, 0);
}

JointVector random_vector(int n, std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  JointVector v(n);
  for (int i = 0; i < n; ++i) v[i] = u(rng);
  return v;
}

Vec3 rotation_log(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

// Centres of mass of every body, by forward kinematics alone.
void centres_of_mass(Chain& c, const JointVector& q, Vec3* com) {
  forward_kinematics(c.model, c.ws, q);
  for (int i = 0; i < c.model.dof; ++i) com[i] = c.ws.body_pose[i] * c.model.body[i].com;
}

double potential_energy(Chain& c, const JointVector& q) {
  Vec3 com[kMaxJoints];
  centres_of_mass(c, q, com);
  double U = 0.0;
  for (int i = 0; i < c.model.dof; ++i) U -= c.model.body[i].mass * c.model.gravity_base.dot(com[i]);
  return U;
}

class ModelOnRandomChains : public ::testing::TestWithParam<unsigned> {
 protected:
  void SetUp() override {
    test_support::RandomChainOptions options;
    options.seed = GetParam();
    options.joints = 3 + static_cast<int>(GetParam() % 6);  // 3 .. 8 joints
    load_chain(chain_, options);
    rng_.seed(GetParam() * 7919u);
  }
  Chain chain_;
  std::mt19937 rng_;
};

}  // namespace

TEST_P(ModelOnRandomChains, JacobianMatchesFiniteDifferencesOfForwardKinematics) {
  const int n = chain_.model.dof;
  const JointVector q = random_vector(n, rng_, 1.5);
  Jacobian J, J_local;
  forward_kinematics(chain_.model, chain_.ws, q);
  const Pose pose = frame_pose(chain_.model, chain_.ws, chain_.tip);
  frame_jacobian(chain_.model, chain_.ws, chain_.tip, JacobianFrame::kWorld, J);
  frame_jacobian(chain_.model, chain_.ws, chain_.tip, JacobianFrame::kLocal, J_local);
  const double h = 1e-6;
  for (int j = 0; j < n; ++j) {
    JointVector qp = q, qm = q;
    qp[j] += h;
    qm[j] -= h;
    forward_kinematics(chain_.model, chain_.ws, qp);
    const Pose Pp = frame_pose(chain_.model, chain_.ws, chain_.tip);
    forward_kinematics(chain_.model, chain_.ws, qm);
    const Pose Pm = frame_pose(chain_.model, chain_.ws, chain_.tip);
    const Vec3 linear = (Pp.p - Pm.p) / (2 * h);
    const Vec3 angular = rotation_log(Pp.R * Pm.R.transpose()) / (2 * h);
    EXPECT_NEAR((J.block<3, 1>(0, j) - linear).norm(), 0.0, 1e-7) << "joint " << j;
    EXPECT_NEAR((J.block<3, 1>(3, j) - angular).norm(), 0.0, 1e-7) << "joint " << j;
    EXPECT_NEAR((J_local.block<3, 1>(0, j) - pose.R.transpose() * linear).norm(), 0.0, 1e-7);
    EXPECT_NEAR((J_local.block<3, 1>(3, j) - pose.R.transpose() * angular).norm(), 0.0, 1e-7);
  }
}

TEST_P(ModelOnRandomChains, InverseDynamicsEqualsMassCoriolisAndGravityTerms) {
  const int n = chain_.model.dof;
  for (int trial = 0; trial < 5; ++trial) {
    const JointVector q = random_vector(n, rng_, 1.5), qd = random_vector(n, rng_, 2.0),
                      qdd = random_vector(n, rng_, 3.0);
    JointVector tau, g, c;
    JointMatrix M, C;
    inverse_dynamics(chain_.model, chain_.ws, q, qd, qdd, tau);
    mass_matrix(chain_.model, chain_.ws, q, M);
    gravity_torques(chain_.model, chain_.ws, q, g);
    coriolis_torques(chain_.model, chain_.ws, q, qd, c);
    coriolis_matrix(chain_.model, chain_.ws, q, qd, C);
    EXPECT_NEAR((tau - (M * qdd + c + g)).norm(), 0.0, 1e-9 * (1.0 + tau.norm()));
    EXPECT_NEAR((C * qd - c).norm(), 0.0, 1e-9 * (1.0 + c.norm()));
  }
}

TEST_P(ModelOnRandomChains, GravityTorqueIsTheGradientOfPotentialEnergy) {
  const int n = chain_.model.dof;
  const JointVector q = random_vector(n, rng_, 1.5);
  JointVector g;
  gravity_torques(chain_.model, chain_.ws, q, g);
  const double h = 1e-6;
  for (int j = 0; j < n; ++j) {
    JointVector qp = q, qm = q;
    qp[j] += h;
    qm[j] -= h;
    const double dU = (potential_energy(chain_, qp) - potential_energy(chain_, qm)) / (2 * h);
    EXPECT_NEAR(g[j], dU, 1e-6 * (1.0 + std::abs(dU))) << "joint " << j;
  }
}

// M from the kinetic energy of each body: sum m Jc^T Jc + Jw^T I_world Jw, with the centre-of-mass
// Jacobians Jc taken by finite differences of forward kinematics.
TEST_P(ModelOnRandomChains, MassMatrixEqualsKineticEnergyOfTheBodies) {
  const int n = chain_.model.dof;
  const JointVector q = random_vector(n, rng_, 1.5);
  JointMatrix M;
  mass_matrix(chain_.model, chain_.ws, q, M);
  forward_kinematics(chain_.model, chain_.ws, q);
  Pose pose[kMaxJoints];
  for (int i = 0; i < n; ++i) pose[i] = chain_.ws.body_pose[i];
  Eigen::MatrixXd expected = Eigen::MatrixXd::Zero(n, n);
  const double h = 1e-6;
  std::vector<Eigen::MatrixXd> Jc(n, Eigen::MatrixXd::Zero(3, n)), Jw(n, Eigen::MatrixXd::Zero(3, n));
  for (int j = 0; j < n; ++j) {
    JointVector qp = q, qm = q;
    qp[j] += h;
    qm[j] -= h;
    Vec3 cp[kMaxJoints], cm[kMaxJoints];
    Pose Pp[kMaxJoints], Pm[kMaxJoints];
    centres_of_mass(chain_, qp, cp);
    for (int i = 0; i < n; ++i) Pp[i] = chain_.ws.body_pose[i];
    centres_of_mass(chain_, qm, cm);
    for (int i = 0; i < n; ++i) Pm[i] = chain_.ws.body_pose[i];
    for (int i = 0; i < n; ++i) {
      Jc[i].col(j) = (cp[i] - cm[i]) / (2 * h);
      Jw[i].col(j) = rotation_log(Pp[i].R * Pm[i].R.transpose()) / (2 * h);
    }
  }
  for (int i = 0; i < n; ++i) {
    const Mat3 I_world = pose[i].R * chain_.model.body[i].inertia_about_com * pose[i].R.transpose();
    expected += chain_.model.body[i].mass * Jc[i].transpose() * Jc[i] + Jw[i].transpose() * I_world * Jw[i];
  }
  EXPECT_NEAR((M - expected).norm(), 0.0, 1e-6 * (1.0 + M.norm()));
  EXPECT_NEAR((M - M.transpose()).norm(), 0.0, 1e-12);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(M);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
}

TEST_P(ModelOnRandomChains, MassMatrixDerivativeMinusTwoCoriolisIsSkewSymmetric) {
  const int n = chain_.model.dof;
  const JointVector q = random_vector(n, rng_, 1.5), qd = random_vector(n, rng_, 2.0);
  const double h = 1e-6;
  JointMatrix Mp, Mm, C;
  mass_matrix(chain_.model, chain_.ws, q + h * qd, Mp);
  mass_matrix(chain_.model, chain_.ws, q - h * qd, Mm);
  coriolis_matrix(chain_.model, chain_.ws, q, qd, C);
  const Eigen::MatrixXd N = (Mp - Mm) / (2 * h) - 2.0 * C;
  EXPECT_NEAR((N + N.transpose()).norm(), 0.0, 1e-6 * (1.0 + C.norm()));
  EXPECT_GT(C.norm(), 1e-6);  // the identity must not hold trivially
}

TEST_P(ModelOnRandomChains, ForwardDynamicsInvertsInverseDynamics) {
  const int n = chain_.model.dof;
  const JointVector q = random_vector(n, rng_, 1.5), qd = random_vector(n, rng_, 2.0),
                    qdd = random_vector(n, rng_, 3.0);
  JointVector tau, qdd_back;
  inverse_dynamics(chain_.model, chain_.ws, q, qd, qdd, tau);
  forward_dynamics(chain_.model, chain_.ws, q, qd, tau, qdd_back);
  EXPECT_NEAR((qdd_back - qdd).norm(), 0.0, 1e-8 * (1.0 + qdd.norm()));
}

INSTANTIATE_TEST_SUITE_P(Seeds, ModelOnRandomChains, ::testing::Range(1u, 13u));

TEST(ModelAlgorithms, AllocateNothing) {
  if (!test_support::allocation_counting_active()) GTEST_SKIP() << "sanitizer build owns malloc";
  Chain c;
  test_support::RandomChainOptions options;
  options.joints = 8;
  load_chain(c, options);
  std::mt19937 rng(3);
  const JointVector q = random_vector(8, rng, 1.0), qd = random_vector(8, rng, 1.0),
                    qdd = random_vector(8, rng, 1.0);
  JointVector tau, out;
  JointMatrix M, C;
  Jacobian J;
  const test_support::AllocationScope scope;
  for (int k = 0; k < 100; ++k) {
    forward_kinematics(c.model, c.ws, q);
    volatile double x = frame_pose(c.model, c.ws, c.tip).p.x();
    (void)x;
    frame_jacobian(c.model, c.ws, c.tip, JacobianFrame::kWorld, J);
    frame_jacobian(c.model, c.ws, c.tip, JacobianFrame::kLocal, J);
    inverse_dynamics(c.model, c.ws, q, qd, qdd, tau);
    mass_matrix(c.model, c.ws, q, M);
    gravity_torques(c.model, c.ws, q, out);
    coriolis_torques(c.model, c.ws, q, qd, out);
    coriolis_matrix(c.model, c.ws, q, qd, C);
    forward_dynamics(c.model, c.ws, q, qd, tau, out);
  }
  EXPECT_EQ(scope.allocations(), 0u);
}

TEST(ModelAlgorithms, AllocationCounterSeesAnAllocation) {
  if (!test_support::allocation_counting_active()) GTEST_SKIP() << "sanitizer build owns malloc";
  const test_support::AllocationScope scope;
  // Through volatile pointers so the compiler cannot elide the pair.
  void* (*volatile allocate)(size_t) = std::malloc;
  void (*volatile release)(void*) = std::free;
  release(allocate(64));
  EXPECT_EQ(scope.allocations(), 1u);
}

TEST(ModelLoader, FoldsAFixedPayloadIntoItsBody) {
  test_support::RandomChainOptions with, without;
  with.seed = without.seed = 5;
  without.with_fixed_mass = false;
  Chain a, b;
  load_chain(a, with);
  load_chain(b, without);
  // Same chain, but the last body of `a` carries the 0.3 kg payload as well.
  const int last = a.model.dof - 1;
  EXPECT_NEAR(a.model.body[last].mass, b.model.body[last].mass + 0.3, 1e-12);
  JointVector q = JointVector::Zero(a.model.dof);
  JointVector ga, gb;
  gravity_torques(a.model, a.ws, q, ga);
  gravity_torques(b.model, b.ws, q, gb);
  EXPECT_GT((ga - gb).norm(), 1e-3);
  EXPECT_GE(find_frame(a.model, "payload"), 0);
  EXPECT_EQ(a.model.frame[find_frame(a.model, "payload")].body, last);
}
