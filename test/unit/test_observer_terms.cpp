// observer_terms against the full matrices: p = M qd, C^T qd from coriolis_matrix, g; and
// observer_terms_from_kinematics (the control tick's pass on its own kinematics) with its M
// against mass_matrix().
#include <gtest/gtest.h>

#include <random>

#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/momentum.h"
#include "core/model/urdf_loader.h"
#include "test/support/alloc_counter.h"
#include "test/support/random_chain.h"

using namespace suture;

TEST(ObserverTerms, EqualTheFullMatricesOnRandomChains) {
  for (unsigned seed = 1; seed <= 12; ++seed) {
    test_support::RandomChainOptions options;
    options.seed = seed;
    options.joints = 3 + static_cast<int>(seed % 6);
    const std::string path = test_support::write_temp_file("chain.urdf", test_support::random_chain_urdf(options));
    RobotModel model;
    ModelWorkspace ws;
    LoadError error;
    ASSERT_TRUE(load_urdf(path.c_str(), &model, &error)) << error.message;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-2.0, 2.0);
    JointVector q(model.dof), qd(model.dof);
    for (int i = 0; i < model.dof; ++i) q[i] = u(rng), qd[i] = u(rng);
    JointMatrix M, C;
    JointVector g, p, ctqd, g2;
    mass_matrix(model, ws, q, M);
    coriolis_matrix(model, ws, q, qd, C);
    gravity_torques(model, ws, q, g);
    observer_terms(model, ws, q, qd, p, ctqd, g2);
    const JointVector ctqd_full = C.transpose() * qd;
    EXPECT_NEAR((p - M * qd).norm(), 0.0, 1e-12 * (1 + p.norm())) << seed;
    EXPECT_NEAR((ctqd - ctqd_full).norm(), 0.0, 1e-12 * (1 + ctqd_full.norm())) << seed;
    EXPECT_NEAR((g2 - g).norm(), 0.0, 1e-12 * (1 + g.norm())) << seed;
    EXPECT_GT(ctqd_full.norm(), 1e-6);
  }
}

TEST(ObserverTerms, FromKinematicsEqualTheFullMatricesAndKeepTheKinematics) {
  for (unsigned seed = 21; seed <= 32; ++seed) {
    test_support::RandomChainOptions options;
    options.seed = seed;
    options.joints = 2 + static_cast<int>(seed % 7);
    const std::string path = test_support::write_temp_file("chain.urdf", test_support::random_chain_urdf(options));
    RobotModel model;
    ModelWorkspace ws, reference_ws;
    LoadError error;
    ASSERT_TRUE(load_urdf(path.c_str(), &model, &error)) << error.message;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-2.0, 2.0);
    JointVector q(model.dof), qd(model.dof);
    for (int i = 0; i < model.dof; ++i) q[i] = u(rng), qd[i] = u(rng);
    JointMatrix M, C, M2;
    JointVector g;
    mass_matrix(model, reference_ws, q, M);
    coriolis_matrix(model, reference_ws, q, qd, C);
    gravity_torques(model, reference_ws, q, g);
    const JointVector ctqd_full = C.transpose() * qd;

    forward_kinematics(model, ws, q);
    Pose kinematics[kMaxJoints];
    for (int i = 0; i < model.dof; ++i) kinematics[i] = ws.body_pose[i];
    JointVector p, ctqd, g2;
    observer_terms_from_kinematics(model, ws, qd, p, ctqd, g2, &M2);
    EXPECT_NEAR((M2 - M).norm(), 0.0, 1e-12 * (1 + M.norm())) << seed;
    EXPECT_NEAR((M2 - M2.transpose()).norm(), 0.0, 0.0) << seed;
    EXPECT_NEAR((p - M * qd).norm(), 0.0, 1e-12 * (1 + p.norm())) << seed;
    EXPECT_NEAR((ctqd - ctqd_full).norm(), 0.0, 1e-12 * (1 + ctqd_full.norm())) << seed;
    EXPECT_NEAR((g2 - g).norm(), 0.0, 1e-12 * (1 + g.norm())) << seed;
    for (int i = 0; i < model.dof; ++i) {  // what frame_pose / frame_jacobian read afterwards
      EXPECT_EQ(ws.body_pose[i].R, kinematics[i].R) << seed;
      EXPECT_EQ(ws.body_pose[i].p, kinematics[i].p) << seed;
    }
    // Without M the other terms are the same numbers.
    JointVector p3, ctqd3, g3;
    observer_terms_from_kinematics(model, ws, qd, p3, ctqd3, g3);
    EXPECT_EQ(p3, p);
    EXPECT_EQ(ctqd3, ctqd);
    EXPECT_EQ(g3, g2);
  }
}

TEST(ObserverTerms, AllocateNothing) {
  if (!test_support::allocation_counting_active()) GTEST_SKIP() << "sanitizer build owns malloc";
  RobotModel model;
  ModelWorkspace ws;
  LoadError error;
  ASSERT_TRUE(load_urdf(SUTURE_SOURCE_DIR "/config/urdf/mtmr.urdf", &model, &error)) << error.message;
  const JointVector q = JointVector::Constant(model.dof, 0.2), qd = JointVector::Constant(model.dof, 0.3);
  JointVector p, c, g;
  JointMatrix M;
  const test_support::AllocationScope scope;
  for (int k = 0; k < 100; ++k) {
    observer_terms(model, ws, q, qd, p, c, g);
    observer_terms_from_kinematics(model, ws, qd, p, c, g, &M);
  }
  EXPECT_EQ(scope.allocations(), 0u);
}
