// The view's geometry (app/view) against independent computations: the URDF joint frames
// (urdfdom, every joint) against core/model's forward kinematics (its own loader, the moving
// chain only); the needle and the planned circle against their definitions; f_nt against the
// force split by hand; the decoder's refusal of a damaged message.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <string>

#include "app/view/foxglove_json.h"
#include "app/view/urdf_frames.h"
#include "app/view/view_state.h"
#include "core/model/kinematics.h"
#include "core/model/urdf_loader.h"
#include "msgs/telemetry.h"
#include "suture_msgs_fault_t.h"
#include "suture_msgs_slave_state_t.h"

namespace suture::app::view {
namespace {

const std::string kPsm = SUTURE_SOURCE_DIR "/config/urdf/psm_lnd.urdf";

Vec3 vec_of(const nlohmann::json& p) { return Vec3(p["x"], p["y"], p["z"]); }

TEST(ViewUrdfFrames, ChainOfJointFramesIsTheModelsForwardKinematics) {
  UrdfFrames frames;
  std::string error;
  ASSERT_TRUE(load_urdf_frames(kPsm, &frames, &error)) << error;
  RobotModel model;
  LoadError load_error;
  ASSERT_TRUE(load_urdf(kPsm.c_str(), &model, &load_error)) << load_error.message;
  ASSERT_EQ(static_cast<int>(frames.moving_joints.size()), model.dof);
  const int tip = find_frame(model, "tool_tip");
  ASSERT_GE(tip, 0);
  ModelWorkspace ws;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  for (int trial = 0; trial < 20; ++trial) {
    JointVector q(model.dof);
    double values[8] = {};
    for (int i = 0; i < model.dof; ++i) values[i] = q[i] = (i == 2 ? 0.1 + 0.1 * u(rng) : u(rng));
    forward_kinematics(model, ws, q);
    const Pose expected = frame_pose(model, ws, tip);
    // Walk the joint frames from the root to tool_tip's link, child by child.
    std::string link = "tool_tip";
    Pose chain;
    bool reached_root = false;
    for (int guard = 0; guard < 32 && !reached_root; ++guard) {
      const UrdfJointFrame* joint = nullptr;
      for (const UrdfJointFrame& j : frames.joints) {
        if (j.child_link == link) joint = &j;
      }
      ASSERT_NE(joint, nullptr) << "no joint has child " << link;
      chain = joint_transform(*joint, joint->moving_index >= 0 ? values[joint->moving_index] : 0.0) * chain;
      link = joint->parent_link;
      reached_root = link == frames.root_link;
    }
    ASSERT_TRUE(reached_root);
    EXPECT_LT((chain.p - expected.p).norm(), 1e-12) << "trial " << trial;
    EXPECT_LT((chain.R - expected.R).norm(), 1e-12) << "trial " << trial;
  }
}

// A state with a stitch frame turned about z and PSM1 holding the needle with its tip at a
// given pose in the stitch frame.
ViewState* state_with_needle(const Pose& stitch, const Pose& tip_in_stitch, const Vec3& force) {
  static ViewState s;
  s.has_status = true;
  s.status = suture_msgs_assist_status_t{};
  s.status.has_stitch = 1;
  s.status.phase = SUTURE_MSGS_ASSIST_STATUS_T_PHASE_INSERTION;
  msgs::pose_to_fields(stitch, s.status.stitch_position, s.status.stitch_orientation);
  s.has_stitch = true;
  s.stitch = suture_msgs_stitch_t{};
  s.stitch.radius = 0.00875;
  s.stitch.base_angle = 0.85;
  s.stitch.insertion_angle = 0.15;
  s.stitch.extraction_angle = 0.75;
  s.psm[0].seen = true;
  s.psm[0].needle_valid = true;
  s.psm[0].needle_tip_in_stitch = tip_in_stitch;
  s.psm[0].fused_force = force;
  s.psm[1] = PsmView{};
  return &s;
}

TEST(ViewScene, NeedleIsAHalfCircleOfTheRadiusBehindThePublishedTip) {
  Pose stitch;
  stitch.R = Eigen::AngleAxisd(0.3, Vec3::UnitZ()).toRotationMatrix();
  stitch.p = Vec3(0.01, -0.02, -0.11);
  Pose tip;
  tip.R = Eigen::AngleAxisd(0.7, Vec3(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  tip.p = Vec3(0.003, 0.001, -0.004);
  const ViewState* s = state_with_needle(stitch, tip, Vec3::Zero());
  const nlohmann::json scene = compose_scene_update(*s, 1000);
  const nlohmann::json* needle = nullptr;
  const nlohmann::json* circle = nullptr;
  for (const nlohmann::json& e : scene["entities"]) {
    if (e["id"] == "needle") needle = &e;
    if (e["id"] == "planned_circle") circle = &e;
  }
  ASSERT_NE(needle, nullptr);
  ASSERT_NE(circle, nullptr);
  EXPECT_EQ((*needle)["frame_id"], "world");
  const nlohmann::json& points = (*needle)["lines"][0]["points"];
  ASSERT_GE(points.size(), 10u);
  const Pose tip_world = stitch * tip;
  EXPECT_LT((vec_of(points[0]) - tip_world.p).norm(), 1e-12) << "the needle starts at its tip";
  // The tip frame's z axis points from the needle's centre to the tip (core/stitch): the centre
  // is r behind the tip along -z_t; every point lies at r from it, in the plane normal to y_t.
  const double r = 0.00875;
  const Vec3 centre = tip_world.p - r * tip_world.R.col(2);
  for (const nlohmann::json& p : points) {
    EXPECT_NEAR((vec_of(p) - centre).norm(), r, 1e-12);
    EXPECT_NEAR((vec_of(p) - centre).dot(tip_world.R.col(1)), 0.0, 1e-12);
  }
  EXPECT_NEAR((vec_of(points.back()) - vec_of(points[0])).norm(), 2.0 * r, 1e-12) << "half a circle";
  // The planned circle, in the stitch frame: the x-z circle of radius r about the origin.
  for (const nlohmann::json& p : (*circle)["lines"][0]["points"]) {
    EXPECT_NEAR(vec_of(p).norm(), r, 1e-12);
    EXPECT_NEAR(vec_of(p).y(), 0.0, 1e-15);
  }
}

TEST(ViewScene, OutOfTangentForceIsTheForceAcrossTheNeedleTangent) {
  const Pose stitch;
  Pose tip;
  tip.R = Eigen::AngleAxisd(0.4, Vec3::UnitY()).toRotationMatrix();
  const Vec3 tangent = tip.R.col(0);  // x_t: the direction of travel
  const Vec3 across = tip.R.col(2);
  double fnt = -1.0;
  ASSERT_TRUE(out_of_tangent_force_now(*state_with_needle(stitch, tip, 2.0 * tangent), &fnt));
  EXPECT_NEAR(fnt, 0.0, 1e-12);
  ASSERT_TRUE(out_of_tangent_force_now(*state_with_needle(stitch, tip, 2.0 * tangent + 0.5 * across), &fnt));
  EXPECT_NEAR(fnt, 0.5, 1e-12);
  ViewState* s = state_with_needle(stitch, tip, across);
  s->psm[0].needle_valid = false;
  EXPECT_FALSE(out_of_tangent_force_now(*s, &fnt)) << "no needle, no f_nt";
}

TEST(ViewState, ADamagedMessageIsRefusedNamingTheChannel) {
  suture_msgs_slave_state_t m{};
  m.arm = 2;
  m.count = 7;
  m.tip_orientation[0] = m.needle_orientation[0] = 1.0;
  const int size = suture_msgs_slave_state_t_encoded_size(&m);
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  ASSERT_EQ(suture_msgs_slave_state_t_encode(bytes.data(), 0, size, &m), size);
  static ViewState s;
  std::string error;
  EXPECT_TRUE(ingest(&s, "PSM1/state", bytes.data(), bytes.size(), 1, &error)) << error;
  EXPECT_TRUE(s.psm[0].seen);
  EXPECT_FALSE(ingest(&s, "PSM2/state", bytes.data(), bytes.size() - 3, 1, &error));
  EXPECT_NE(error.find("PSM2/state"), std::string::npos) << error;
  EXPECT_FALSE(s.psm[1].seen);
  EXPECT_EQ(s.undecodable, 1u);
}


TEST(ViewState, AFaultIsShownWhileActiveAndLoggedWhenRaisedAndCleared) {
  static ViewState s;
  suture_msgs_fault_t f{};
  f.source = SUTURE_MSGS_FAULT_T_SOURCE_BUS;
  f.code = 1;
  f.arm = -1;
  f.active = 1;
  msgs::set_fault_text(f, "MTMR/state lost: 63.0 ms old (limit 50.0): slaves hold, assist paused");
  std::vector<uint8_t> bytes(static_cast<size_t>(suture_msgs_fault_t_encoded_size(&f)));
  auto feed = [&] {
    ASSERT_EQ(suture_msgs_fault_t_encode(bytes.data(), 0, static_cast<int>(bytes.size()), &f), static_cast<int>(bytes.size()));
    std::string error;
    ASSERT_TRUE(ingest(&s, "slave/faults", bytes.data(), bytes.size(), 1, &error)) << error;
  };
  feed();
  nlohmann::json status = compose_assist_status(s, 1);
  ASSERT_EQ(status["active_faults"].size(), 1u);
  EXPECT_EQ(status["active_faults"][0]["text"], "MTMR/state lost: 63.0 ms old (limit 50.0): slaves hold, assist paused");
  EXPECT_EQ(status["active_faults"][0]["channel"], "slave/faults");
  ASSERT_FALSE(s.log.empty());
  EXPECT_EQ(s.log.back().level, 4);
  EXPECT_NE(s.log.back().message.find("bus fault 1 raised"), std::string::npos) << s.log.back().message;
  f.active = 0;
  msgs::set_fault_text(f, "MTMR/state: hold released");
  feed();
  EXPECT_TRUE(compose_assist_status(s, 2)["active_faults"].empty());
  EXPECT_EQ(s.log.back().level, 2);
  EXPECT_NE(s.log.back().message.find("cleared"), std::string::npos) << s.log.back().message;
}

}  // namespace
}  // namespace suture::app::view
