// The collision monitor's closed-form bounds (core/safety/collision_bounds.h) against independent
// minimisations (golden-section search along the segment of the exact point distances), and the
// monitor with them against the monitor that asks libccd for every pair: the same answers and the
// same published distances, bit for bit, on random capsule-capsule and capsule-box pairs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "core/safety/collision_bounds.h"
#include "core/safety/collision_monitor.h"
#include "test/support/capsule_stick.h"

using namespace suture;

namespace {

using test_support::capsule_stick;

double point_segment_distance(const Vec3& x, const Vec3& p, const Vec3& q) {
  const Vec3 d = q - p;
  const double t = d.squaredNorm() > 0.0 ? std::clamp((x - p).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
  return (x - (p + t * d)).norm();
}

// min over s of f(p + s (q - p)) for f convex along the segment.
template <class F>
double golden_minimum(const Vec3& p, const Vec3& q, F f) {
  double lo = 0.0, hi = 1.0;
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int i = 0; i < 200; ++i) {
    const double m1 = hi - g * (hi - lo), m2 = lo + g * (hi - lo);
    if (f(p + m1 * (q - p)) < f(p + m2 * (q - p))) hi = m2;
    else lo = m1;
  }
  return std::min({f(p + 0.5 * (lo + hi) * (q - p)), f(p), f(q)});
}

double box_signed_distance(const Vec3& x, const WorldBox& b) {
  const Vec3 local = b.rotation.transpose() * (x - b.center);
  const Vec3 beyond = local.cwiseAbs() - b.half_extents;
  if (beyond.maxCoeff() > 0.0) return beyond.cwiseMax(0.0).norm();
  return beyond.maxCoeff();
}

Mat3 rotation_rpy(double r, double p, double y) {
  return (Eigen::AngleAxisd(y, Vec3::UnitZ()) * Eigen::AngleAxisd(p, Vec3::UnitY()) * Eigen::AngleAxisd(r, Vec3::UnitX()))
      .toRotationMatrix();
}

}  // namespace

TEST(CollisionBounds, TwoSegmentsDistanceIsExactAndNearParallelOnesAreBracketed) {
  // Skew perpendicular segments 7 mm apart along z, crossing in projection: exactly 7 mm.
  const DistanceBounds cross = segment_segment_distance_bounds(Vec3(-0.05, 0, 0), Vec3(0.05, 0, 0), Vec3(0, -0.05, 0.007),
                                                               Vec3(0, 0.05, 0.007));
  EXPECT_NEAR(cross.lower, 0.007, 1e-15);
  EXPECT_NEAR(cross.upper, 0.007, 1e-15);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(-0.1, 0.1), tiny(-1e-7, 1e-7);
  int parallel = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 p1(x(rng), x(rng), x(rng)), q1(x(rng), x(rng), x(rng)), p2(x(rng), x(rng), x(rng));
    // A third of them parallel to within 1e-6 rad or exactly.
    Vec3 q2(x(rng), x(rng), x(rng));
    if (trial % 3 == 0) {
      q2 = p2 + (q1 - p1) * 0.7 + Vec3(tiny(rng), tiny(rng), tiny(rng)) * (trial % 2);
      ++parallel;
    }
    const double expected = golden_minimum(p1, q1, [&](const Vec3& s) { return point_segment_distance(s, p2, q2); });
    const DistanceBounds d = segment_segment_distance_bounds(p1, q1, p2, q2);
    EXPECT_LE(d.lower, expected + 1e-12) << trial;
    EXPECT_GE(d.upper, expected - 1e-12) << trial;
    if (d.lower > 0.0 || trial % 3 != 0) {
      EXPECT_NEAR(d.lower, d.upper, 1e-15) << trial;  // exact where it claims to be
    }
    if (trial % 3 != 0) {
      EXPECT_NEAR(d.upper, expected, 1e-9) << trial;
    }
  }
  EXPECT_EQ(parallel, 1000);
}

TEST(CollisionBounds, SegmentBoxBoundsBracketTheSignedDistance) {
  const WorldBox box{Vec3(0.01, -0.02, -0.1), rotation_rpy(0.3, -0.2, 0.5), Vec3(0.04, 0.03, 0.015)};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> x(-0.09, 0.09), z(-0.17, -0.03);
  int inside = 0, decided_apart = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 a(x(rng), x(rng), z(rng)), b(x(rng), x(rng), z(rng));
    const double expected = golden_minimum(a, b, [&](const Vec3& s) { return box_signed_distance(s, box); });
    const DistanceBounds d = segment_box_distance_bounds(a, b, box.center, box.rotation, box.half_extents);
    EXPECT_LE(d.lower, expected + 1e-12) << trial;
    EXPECT_GE(d.upper, expected - 1e-12) << trial;
    inside += expected < 0.0;
    decided_apart += d.lower > 0.0;
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(decided_apart, 1000);
  // A point's signed distance: 5 mm above the top face; 4 mm under it, inside.
  EXPECT_NEAR(point_box_signed_distance(Vec3(0, 0, 0.02), Vec3(0.04, 0.03, 0.015)), 0.005, 1e-15);
  EXPECT_NEAR(point_box_signed_distance(Vec3(0, 0, 0.011), Vec3(0.04, 0.03, 0.015)), -0.004, 1e-15);
}

// The monitor with the bounds and the one asking libccd for every pair (closed_form_bounds off):
// every clear/not-clear answer over a sweep of thresholds, and every bisected distance, alike.
TEST(CollisionBounds, TheMonitorAnswersAsLibccdAlone) {
  CollisionSettings s;
  s.enabled = true;
  s.region_count = 1;
  CollisionRegionSettings& phantom = s.region[0];
  std::snprintf(phantom.name, sizeof phantom.name, "phantom");
  phantom.kind = CollisionRegionKind::kBox;
  phantom.center = Vec3(0.0, 0.0, -0.1);
  phantom.rotation = rotation_rpy(0.05, -0.1, 0.4);
  phantom.half_extents = Vec3(0.04, 0.03, 0.015);
  phantom.opening_half_width = 0.01;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> x(-0.07, 0.07), z(-0.15, -0.04), radius(0.001, 0.005), opening(-0.03, 0.03);
  const double thresholds[] = {-0.004, -0.001, 0.0, 0.001, 0.003, 0.006, 0.012};
  uint64_t bound_decisions = 0, libccd_with = 0, libccd_without = 0, clear_with = 0, clear_without = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const RobotModel a = capsule_stick(Vec3(x(rng), x(rng), z(rng)), Vec3(x(rng), x(rng), z(rng)), radius(rng), "shaft");
    const RobotModel b = capsule_stick(Vec3(x(rng), x(rng), z(rng)), Vec3(x(rng), x(rng), z(rng)), radius(rng), "jaws");
    static CollisionMonitorState with, without;
    std::string error;
    ASSERT_TRUE(collision_monitor_init(with, a, Pose::identity(), b, Pose::identity(), s, &error)) << error;
    ASSERT_TRUE(collision_monitor_init(without, a, Pose::identity(), b, Pose::identity(), s, &error)) << error;
    without.closed_form_bounds = false;
    const Vec3 centre(opening(rng), opening(rng), 0.0);
    collision_set_opening(with, centre);
    collision_set_opening(without, centre);
    JointVector q[kCollisionArms] = {JointVector::Zero(1), JointVector::Zero(1)};
    const uint64_t with0 = with.narrow_phase_tests, without0 = without.narrow_phase_tests;
    for (double t : thresholds) {
      int first_with = -2, first_without = -2;
      EXPECT_EQ(collision_all_clear(with, q, t, &first_with), collision_all_clear(without, q, t, &first_without))
          << trial << " " << t;
      EXPECT_EQ(first_with, first_without) << trial << " " << t;
    }
    clear_with += with.narrow_phase_tests - with0;
    clear_without += without.narrow_phase_tests - without0;
    for (int p = 0; p < with.pair_count; ++p) {
      const double dw = collision_pair_distance(with, p, q), dn = collision_pair_distance(without, p, q);
      EXPECT_EQ(dw, dn) << trial << " pair " << p;
    }
    bound_decisions += with.bound_decisions;
    libccd_with += with.narrow_phase_tests;
    libccd_without += without.narrow_phase_tests;
    EXPECT_EQ(without.bound_decisions, 0u);
  }
  EXPECT_GT(bound_decisions, 0u);
  // The tick's question (clear of a threshold?) seldom needs libccd; a bisected distance still
  // does for its last steps, those within the 1 um band.
  EXPECT_LT(clear_with * 5, clear_without) << clear_with << " of " << clear_without;
  EXPECT_LT(libccd_with, libccd_without);
  std::printf("libccd calls with the bounds %llu (the clear tests %llu), without %llu (%llu); bound decisions %llu\n",
              static_cast<unsigned long long>(libccd_with), static_cast<unsigned long long>(clear_with),
              static_cast<unsigned long long>(libccd_without), static_cast<unsigned long long>(clear_without),
              static_cast<unsigned long long>(bound_decisions));
}
