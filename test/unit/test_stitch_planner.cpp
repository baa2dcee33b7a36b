// The stitch frame, the tip path of eq. (2), the closest point of eq. (5), the sigma filter and
// the trapezoidal law, each against closed forms or finite differences.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/stitch/needle_path.h"
#include "core/stitch/stitch_frame.h"
#include "core/stitch/trapezoidal_law.h"

using namespace suture;

namespace {

StitchSelection flat_selection(double chord) {
  // Tissue surface z = 0 in the world, fingers pointing down into it.
  StitchSelection s;
  s.insertion_point = Vec3(0.03 + chord / 2, 0.01, 0.0);
  s.extraction_point = Vec3(0.03 - chord / 2, 0.01, 0.0);
  s.insertion_finger = Vec3(0.0, 0.0, -1.0);
  s.extraction_finger = Vec3(0.0, 0.0, -1.0);
  return s;
}

NeedlePath path_of(const StitchFrame& f, double beta_i = 0.0, double beta_e = 0.0) {
  NeedlePath p;
  p.radius = f.radius;
  p.base_angle = f.base_angle;
  p.insertion_angle = beta_i;
  p.extraction_angle = beta_e;
  return p;
}

}  // namespace

TEST(StitchFrame, AxesFollowTheSelectionAndTheCentreIsOutsideTheTissue) {
  StitchFrame f;
  ASSERT_EQ(make_stitch_frame(flat_selection(0.012), StitchLimits{}, &f), StitchRejection::kNone);
  EXPECT_NEAR((f.frame.R.col(0) - Vec3(1, 0, 0)).norm(), 0.0, 1e-12);  // from x_e to x_i
  EXPECT_NEAR((f.frame.R.col(2) - Vec3(0, 0, 1)).norm(), 0.0, 1e-12);  // out of the tissue
  EXPECT_NEAR((f.frame.R.transpose() * f.frame.R - Mat3::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(f.frame.R.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(2 * f.radius * std::sin(f.base_angle / 2), 0.012, 1e-12);
  EXPECT_GT(f.frame.p.z(), 0.0);
  EXPECT_NEAR((f.frame.p - f.insertion_point).norm(), f.radius, 1e-12);
  EXPECT_NEAR((f.frame.p - f.extraction_point).norm(), f.radius, 1e-12);
}

TEST(StitchFrame, RefusesBadSelections) {
  StitchFrame f;
  EXPECT_EQ(make_stitch_frame(flat_selection(0.0002), StitchLimits{}, &f), StitchRejection::kCoincidentPoints);
  EXPECT_EQ(make_stitch_frame(flat_selection(0.0176), StitchLimits{}, &f), StitchRejection::kTooFarApart);
  StitchSelection parallel = flat_selection(0.012);
  parallel.insertion_finger = parallel.extraction_finger = Vec3(1, 0, 0);
  EXPECT_EQ(make_stitch_frame(parallel, StitchLimits{}, &f), StitchRejection::kParallelNormals);
  StitchSelection opposite = flat_selection(0.012);
  opposite.extraction_finger = -opposite.insertion_finger;
  EXPECT_EQ(make_stitch_frame(opposite, StitchLimits{}, &f), StitchRejection::kParallelNormals);
  EXPECT_STREQ(stitch_rejection_text(StitchRejection::kTooFarApart),
               "points farther apart than the needle diameter");
}

TEST(NeedlePath, StartsAtInsertionPassesTheDeepestPointAndEndsAtExtraction) {
  StitchFrame f;
  ASSERT_EQ(make_stitch_frame(flat_selection(0.012), StitchLimits{}, &f), StitchRejection::kNone);
  const NeedlePath p = path_of(f);
  EXPECT_NEAR((f.frame * p.tip_position(0.0) - f.insertion_point).norm(), 0.0, 1e-12);
  EXPECT_NEAR((f.frame * p.tip_position(1.0) - f.extraction_point).norm(), 0.0, 1e-12);
  EXPECT_NEAR((p.tip_position(0.5) - Vec3(0, 0, -f.radius)).norm(), 0.0, 1e-12);
  const double depth = -(f.frame * p.tip_position(0.5)).z();
  EXPECT_NEAR(depth, f.radius * (1 - std::cos(f.base_angle / 2)), 1e-12);
}

TEST(NeedlePath, TipFrameXAxisIsTheTangentAndTheTwistMatchesFiniteDifferences) {
  NeedlePath p;
  p.radius = 0.00875;
  p.base_angle = 1.4;
  p.insertion_angle = 0.2;
  p.extraction_angle = 0.3;
  const double h = 1e-6;
  for (double sigma = 0.0; sigma <= 1.0; sigma += 0.05) {
    const Pose pose = p.tip_pose(sigma);
    const Vec3 dp = p.tip_position_derivative(sigma);
    const Vec3 fd = (p.tip_position(sigma + h) - p.tip_position(sigma - h)) / (2 * h);
    EXPECT_NEAR((dp - fd).norm(), 0.0, 1e-9);
    EXPECT_NEAR((pose.R.col(0) - dp.normalized()).norm(), 0.0, 1e-12) << sigma;
    EXPECT_NEAR((pose.R.col(1) - Vec3(0, 1, 0)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((pose.R.col(2) - pose.p.normalized()).norm(), 0.0, 1e-12);  // radial, outward
    // Angular velocity from the rotation's finite difference equals the twist's.
    const double rate = 0.7;
    const Vec6 twist = p.tip_twist(sigma, rate);
    const Eigen::AngleAxisd delta(p.tip_pose(sigma + h * rate).R * p.tip_pose(sigma - h * rate).R.transpose());
    EXPECT_NEAR((twist.tail<3>() - delta.axis() * delta.angle() / (2 * h)).norm(), 0.0, 1e-6);
    EXPECT_NEAR((twist.head<3>() - dp * rate).norm(), 0.0, 1e-15);
  }
  // A rigid needle: the tip frame's pose is the start pose turned about y through the centre.
  const Pose start = p.tip_pose(0.0);
  const Pose later = p.tip_pose(0.6);
  const Mat3 turn = Eigen::AngleAxisd(p.sweep() * 0.6, Vec3::UnitY()).toRotationMatrix();
  EXPECT_NEAR((later.R - turn * start.R).norm(), 0.0, 1e-12);
  EXPECT_NEAR((later.p - turn * start.p).norm(), 0.0, 1e-12);
}

TEST(ClosestSigma, InvertsThePathAndMatchesABruteForceSearch) {
  NeedlePath p;
  p.radius = 0.00875;
  p.base_angle = 1.5;
  p.insertion_angle = 0.3;
  p.extraction_angle = 0.2;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  for (int k = 0; k <= 20; ++k) {
    const double sigma = k / 20.0;
    EXPECT_NEAR(closest_sigma(p, p.tip_position(sigma) * 1.3 + Vec3(0, 0.004, 0), 0.5, 1e-4), sigma, 1e-12);
  }
  for (int trial = 0; trial < 500; ++trial) {
    const Vec3 x(u(rng), u(rng), u(rng));
    if (std::hypot(x.x(), x.z()) < 1e-3) continue;
    const double fast = closest_sigma(p, x, 0.5, 1e-4);
    double best = 0.0, best_distance = 1e9;
    for (int i = 0; i <= 20000; ++i) {
      const double s = i / 20000.0;
      const double dist = (p.tip_position(s) - x).norm();
      if (dist < best_distance) best_distance = dist, best = s;
    }
    EXPECT_NEAR((p.tip_position(fast) - x).norm(), best_distance, 1e-6) << trial;
    (void)best;
  }
}

TEST(ClosestSigma, HoldsThePreviousValueNearTheCentre) {
  NeedlePath p;
  p.radius = 0.00875;
  p.base_angle = 1.5;
  EXPECT_EQ(closest_sigma(p, Vec3(1e-5, 0.003, -1e-5), 0.37, 1e-4), 0.37);
}

TEST(SigmaFilter, StepResponseIsTheDiscreteFirstOrderLag) {
  SigmaFilter f;
  f.gain = 9.0;
  f.reset(0.0);
  for (int k = 1; k <= 50; ++k) {
    const double y = f.update(1.0);
    EXPECT_NEAR(y, 1.0 - std::pow(9.0 / 10.0, k), 1e-12);
  }
  // After k_f periods the backward-Euler lag is within a few % of the continuous 1 - e^-1.
  SigmaFilter g;
  g.gain = 100.0;
  for (int k = 0; k < 100; ++k) g.update(1.0);
  EXPECT_NEAR(g.value, 1.0 - std::exp(-1.0), 0.01);
}

TEST(TrapezoidalLaw, ReachesOneWithBoundedRateAndAccelerationAndIntegratesConsistently) {
  for (const auto& [v, a] : {std::pair{0.2, 0.4}, std::pair{2.0, 1.0}, std::pair{0.5, 10.0}}) {
    TrapezoidalLaw law;
    law.velocity_max = v;
    law.acceleration_max = a;
    double s, r, acc;
    law.evaluate(law.duration(), &s, &r, &acc);
    EXPECT_NEAR(s, 1.0, 1e-12);
    EXPECT_NEAR(r, 0.0, 1e-12);
    const double dt = 1e-4;
    double integral = 0.0, previous_rate = 0.0, previous_sigma = 0.0;
    for (double t = 0.0; t < law.duration(); t += dt) {
      law.evaluate(t + 0.5 * dt, &s, &r, &acc);
      integral += r * dt;
      EXPECT_LE(r, v + 1e-12);
      EXPECT_LE(std::abs(acc), a + 1e-12);
      law.evaluate(t, &s, &r, &acc);
      EXPECT_GE(s, previous_sigma);  // sigma never goes back
      previous_sigma = s;
      EXPECT_LE(std::abs(r - previous_rate), a * dt + 1e-9);  // rate is continuous
      previous_rate = r;
    }
    EXPECT_NEAR(integral, 1.0, 1e-3);
  }
  TrapezoidalLaw slow;  // 0.2 1/s cruise, 0.5 s ramps: 5.5 s
  EXPECT_NEAR(slow.duration(), 0.2 / 0.4 + 1.0 / 0.2, 1e-12);
}
