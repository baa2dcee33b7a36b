// SmallCholesky (core/model/small_cholesky.h) against Eigen's own factorisations: solves,
// trace of the inverse, determinant, and refusal of matrices that are not positive definite.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>

#include "core/model/small_cholesky.h"

using namespace suture;

TEST(SmallCholesky, SolvesInvertsAndTakesTheDeterminantLikeEigen) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 1 + trial % kMaxJoints;
    Eigen::MatrixXd B(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) B(i, j) = u(rng);
    const Eigen::MatrixXd A = B * B.transpose() + 1e-3 * Eigen::MatrixXd::Identity(n, n);
    Eigen::VectorXd b(n);
    for (int i = 0; i < n; ++i) b[i] = u(rng);

    SmallCholesky<kMaxJoints> cholesky;
    ASSERT_TRUE(cholesky.factor(A, n)) << trial;
    Eigen::VectorXd x = b;
    cholesky.solve_in_place(x);
    const Eigen::VectorXd expected = A.fullPivLu().solve(b);
    const double cond = 1.0 / A.fullPivLu().rcond();
    EXPECT_NEAR((x - expected).norm(), 0.0, 1e-14 * cond * (1.0 + expected.norm())) << trial;
    EXPECT_NEAR(cholesky.inverse_trace(), A.inverse().trace(), 1e-13 * cond * A.inverse().trace()) << trial;
    EXPECT_NEAR(cholesky.determinant_sqrt(), std::sqrt(A.determinant()), 1e-12 * std::sqrt(A.determinant())) << trial;
  }
}

TEST(SmallCholesky, RefusesWhatIsNotPositiveDefinite) {
  SmallCholesky<6> cholesky;
  Mat6 A = Mat6::Identity();
  A(3, 3) = 0.0;  // semi-definite
  EXPECT_FALSE(cholesky.factor(A, 6));
  A(3, 3) = -1.0;  // indefinite
  EXPECT_FALSE(cholesky.factor(A, 6));
  A(3, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(cholesky.factor(A, 6));
  Mat6 rank_one = Vec6::Ones() * Vec6::Ones().transpose();  // rounding may leave a tiny pivot; not here
  EXPECT_FALSE(cholesky.factor(rank_one, 6));
}
