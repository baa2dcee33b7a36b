// Console events, force-based touch selection, slave force fusion, the out-of-tangent force and
// the stitch metrics, each against a hand computation.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/estimation/slave_force.h"
#include "core/fsm/console_events.h"
#include "core/metrics/stitch_metrics.h"
#include "core/stitch/touch_selection.h"

using namespace suture;

namespace {

ConsoleSample sample(int64_t ms, bool coag, double right, double left, bool camera = false) {
  ConsoleSample s;
  s.time_ns = ms * 1000000;
  s.coag = coag;
  s.gripper_right = right;
  s.gripper_left = left;
  s.camera = camera;
  return s;
}

Pose touching_pose(const Vec3& p) {
  Pose pose;
  pose.R = Eigen::AngleAxisd(M_PI, Vec3::UnitX()).toRotationMatrix();  // +z of the tip points down
  pose.p = p;
  return pose;
}

}  // namespace

TEST(ConsoleEvents, PedalEdgesAndOneClosurePerSqueezeDespiteTremor) {
  ConsoleEventDetector d;
  EXPECT_EQ(detect_console_events(d, sample(0, false, 1.0, 1.0), false).count, 0);
  ConsoleEvents e = detect_console_events(d, sample(1, true, 1.0, 1.0), false);
  ASSERT_EQ(e.count, 1);
  EXPECT_EQ(e.event[0], FsmEvent::kCoagDown);
  e = detect_console_events(d, sample(2, false, 1.0, 1.0), false);
  EXPECT_EQ(e.event[0], FsmEvent::kCoagUp);
  // The right gripper closes, trembles around the closed threshold, opens, closes again.
  const double angles[] = {0.5, 0.14, 0.16, 0.13, 0.2, 0.3, 0.5, 0.1};
  int closures = 0;
  for (int i = 0; i < 8; ++i) {
    e = detect_console_events(d, sample(3 + i, false, angles[i], 1.0), false);
    for (int k = 0; k < e.count; ++k) closures += e.event[k] == FsmEvent::kGripperRight;
  }
  EXPECT_EQ(closures, 2);
}

TEST(ConsoleEvents, PasswordTimeoutOnlyWithAPartialPassword) {
  ConsoleEventDetector d;
  d.settings.password_timeout_s = 1.0;
  detect_console_events(d, sample(0, false, 1.0, 1.0), false);
  detect_console_events(d, sample(10, false, 0.0, 1.0), true);  // closure at 10 ms
  EXPECT_EQ(detect_console_events(d, sample(900, false, 0.0, 1.0), true).count, 0);
  const ConsoleEvents e = detect_console_events(d, sample(1011, false, 0.0, 1.0), true);
  ASSERT_EQ(e.count, 1);
  EXPECT_EQ(e.event[0], FsmEvent::kPasswordTimeout);
  EXPECT_EQ(detect_console_events(d, sample(3000, false, 0.0, 1.0), false).count, 0);
}

TEST(ConsoleEvents, CameraRisingEdge) {
  ConsoleEventDetector d;
  detect_console_events(d, sample(0, false, 1, 1, false), false);
  EXPECT_TRUE(detect_console_events(d, sample(1, false, 1, 1, true), false).camera_pressed);
  EXPECT_FALSE(detect_console_events(d, sample(2, false, 1, 1, true), false).camera_pressed);
}

TEST(TouchSelection, RecordsBothPointsAndBuildsTheFrame) {
  TouchSelection t;
  touch_reset(t);
  const Vec3 xi(0.006, 0.0, -0.1), xe(-0.006, 0.0, -0.1);
  int results[4] = {};
  auto feed = [&](const Vec3& p, double force, int ticks) {
    for (int k = 0; k < ticks; ++k) ++results[static_cast<int>(touch_update(t, touching_pose(p), force))];
  };
  feed(xi, 0.1, 20);   // approaching: below rho_s
  feed(xi, 0.8, 20);   // pressing
  EXPECT_EQ(results[static_cast<int>(TouchResult::kInsertionRecorded)], 1);
  feed(xe, 0.8, 20);   // still pressing while sliding: no second point until lifted
  EXPECT_EQ(t.stage, TouchStage::kWaitRelease);
  feed(xe, 0.0, 5);
  feed(xe, 1.0, 10);
  EXPECT_EQ(results[static_cast<int>(TouchResult::kStitchAccepted)], 1);
  EXPECT_NEAR((t.frame.insertion_point - xi).norm(), 0.0, 1e-15);
  EXPECT_NEAR((t.frame.extraction_point - xe).norm(), 0.0, 1e-15);
  EXPECT_NEAR((t.frame.frame.R.col(2) - Vec3(0, 0, 1)).norm(), 0.0, 1e-12);
}

// A tissue of stiffness k is indented by F / k when the force reaches rho_s: the point recorded
// is the tip moved back along its finger by that, the surface where the touch began.
TEST(TouchSelection, CorrectsThePointForTheTissueIndentation) {
  TouchSelection t;
  t.settings.tissue_stiffness_N_per_m = 500.0;
  touch_reset(t);
  const double force = 0.8;
  const Pose pressed = touching_pose(Vec3(0.004, 0.001, -0.1));
  for (int k = 0; k < 10; ++k) touch_update(t, pressed, force);
  const Vec3 expected = pressed.p - pressed.R.col(2) * (force / 500.0);
  EXPECT_NEAR((t.selection.insertion_point - expected).norm(), 0.0, 1e-15);
  EXPECT_NEAR(t.selection.insertion_point.z() - pressed.p.z(), (force / 500.0) * -pressed.R.col(2).z(), 1e-15);
}

TEST(TouchSelection, RefusesPointsFartherApartThanTheNeedleAndStartsOver) {
  TouchSelection t;
  touch_reset(t);
  for (int k = 0; k < 10; ++k) touch_update(t, touching_pose(Vec3(0.01, 0, 0)), 1.0);
  for (int k = 0; k < 10; ++k) touch_update(t, touching_pose(Vec3(0.01, 0, 0)), 0.0);
  TouchResult last = TouchResult::kNothing;
  for (int k = 0; k < 10; ++k) {
    const TouchResult r = touch_update(t, touching_pose(Vec3(-0.01, 0, 0)), 1.0);
    if (r != TouchResult::kNothing) last = r;
  }
  EXPECT_EQ(last, TouchResult::kStitchRejected);
  EXPECT_EQ(t.rejection, StitchRejection::kTooFarApart);
  EXPECT_EQ(t.stage, TouchStage::kRestartAfterRelease);  // still pressing: nothing recorded
  touch_update(t, touching_pose(Vec3(-0.01, 0, 0)), 0.0);
  EXPECT_EQ(t.stage, TouchStage::kWaitInsertion);
}

TEST(SlaveForce, TrocarComponentsPlusTheObserverAlongTheShaft) {
  const Mat3 shaft = Eigen::AngleAxisd(0.4, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const Vec3 truth(0.3, -0.7, 1.1);
  const Vec3 local = shaft.transpose() * truth;
  const double trocar[2] = {local.x(), local.y()};
  const Vec3 observer = truth + shaft.col(0) * 5.0;  // the observer is poor sideways: ignored
  EXPECT_NEAR((fuse_slave_force(shaft, trocar, observer) - truth).norm(), 0.0, 1e-12);
}

TEST(SlaveForce, OutOfTangentForceIgnoresTheTangentialComponent) {
  const Mat3 tip = Eigen::AngleAxisd(-0.8, Vec3::UnitY()).toRotationMatrix();
  EXPECT_NEAR(out_of_tangent_force(tip, tip.col(0) * 3.0), 0.0, 1e-12);
  EXPECT_NEAR(out_of_tangent_force(tip, tip.col(0) * 3.0 + tip.col(1) * 0.3 + tip.col(2) * 0.4), 0.5, 1e-12);
}

TEST(StitchMetrics, DistanceToThePlannedArc) {
  NeedlePath p;
  p.radius = 0.01;
  p.base_angle = M_PI / 2;
  EXPECT_NEAR(distance_to_path(p, p.tip_position(0.3) * 1.2), 0.002, 1e-12);
  EXPECT_NEAR(distance_to_path(p, p.tip_position(0.7) + Vec3(0, 0.003, 0)), 0.003, 1e-12);
  const Vec3 above(0.0, 0.0, 0.01);  // the top of the circle, off the arc: nearest arc end
  EXPECT_NEAR(distance_to_path(p, above), (above - p.tip_position(0.0)).norm(), 1e-12);
}

TEST(StitchMetrics, MeterMatchesDirectStatistics) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  PhaseMeter m;
  double sum = 0, max = 0, sq = 0;
  for (int k = 0; k < 1000; ++k) {
    const double f = 2.0 * u(rng), e = 0.001 * u(rng);
    meter_sample(m, 0.001, f, e);
    sum += f, max = std::fmax(max, f), sq += e * e;
  }
  const PhaseMetrics r = meter_result(m, true);
  EXPECT_NEAR(r.time_s, 1.0, 1e-9);
  EXPECT_NEAR(r.fnt_mean_N, sum / 1000, 1e-12);
  EXPECT_EQ(r.fnt_max_N, max);
  EXPECT_NEAR(r.path_rms_m, std::sqrt(sq / 1000), 1e-15);
  EXPECT_TRUE(r.success);
  EXPECT_TRUE(stitch_succeeded(Vec3(0, 0, 0.001), Vec3::Zero(), true, 0.002));
  EXPECT_FALSE(stitch_succeeded(Vec3(0, 0, 0.003), Vec3::Zero(), true, 0.002));
  EXPECT_FALSE(stitch_succeeded(Vec3::Zero(), Vec3::Zero(), false, 0.002));
}
