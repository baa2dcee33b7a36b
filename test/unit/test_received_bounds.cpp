// core/safety: the physical bounds of received messages (received_bounds.h) and the master's
// joint-limit guard (joint_limit_guard.h), and the subscribers that apply them (msgs/lcm_bus.h).
//
// The reach and tip-speed bounds are checked against the closed forms of a planar two-link arm
// (where they are attained) and against the forward kinematics of the MTM (never exceeded). Each
// bounded field is then checked just inside and just outside its bound, with the bound worked
// out here from the configuration's numbers, and with 1e300 and NaN in every double.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "app/config_file.h"
#include "core/assist/assist_config.h"
#include "core/assist/stiffness_filter.h"
#include "app/run_config.h"
#include "core/model/kinematics.h"
#include "core/model/urdf_loader.h"
#include "core/robot/arm_set.h"
#include "core/safety/joint_limit_guard.h"
#include "core/safety/received_bounds.h"
#include "msgs/lcm_bus.h"
#include "test/support/alloc_counter.h"

using namespace suture;
using namespace suture::safety;

namespace {

constexpr double kL1 = 0.3, kL2 = 0.2;  // the planar arm's links, m
constexpr double kV1 = 2.0, kV2 = 3.0;  // its velocity limits, rad/s

// Two revolute joints about z, links kL1 and kL2 along x, a fixed tip at the end.
std::string planar_urdf() {
  char text[4096];
  std::snprintf(text, sizeof text, R"(<?xml version="1.0"?>
<robot name="planar">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="0.15 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="link2"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="%g" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="%g 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="%g" effort="1"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="%g 0 0"/></joint>
</robot>
)",
                kV1, kL1, kV2, kL2);
  return text;
}

bool load_planar(RobotModel* model, int* tip) {
  const std::string path = "/tmp/suture_planar_" + std::to_string(getpid()) + ".urdf";
  std::ofstream(path) << planar_urdf();
  LoadError error;
  const bool ok = load_urdf(path.c_str(), model, &error);
  std::remove(path.c_str());
  *tip = ok ? find_frame(*model, "tip") : -1;
  return ok && *tip >= 0;
}

// The shipped configuration's two masters, and their bounds as `suture master` builds them.
struct Masters {
  RunConfig config;
  ArmSet arms;
  AssistSettings assist;
  ReceivedBounds bounds;

  bool load(std::string* error) {
    ConfigErrors errors;
    if (!load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors)) {
      *error = errors.messages.empty() ? "config" : errors.messages[0];
      return false;
    }
    config.arms[HAL_ARM_PSM1].present = config.arms[HAL_ARM_PSM2].present = false;
    if (!load_arm_set(config, &arms, error) || !assist_settings_from(config, &assist, error)) return false;
    const BoundsSettings settings = bounds_settings_from(config.safety);
    for (int m = 0; m < 2; ++m) {
      const double base[3] = {arms.base_in_world[m].p.x(), arms.base_in_world[m].p.y(), arms.base_in_world[m].p.z()};
      arm_bounds_from(arms.model[m], arms.tip_frame[m], base, settings, &bounds.master[m]);
    }
    bounds.command = command_bounds_from(assist.stiffness.gain, assist.stiffness.k_min, assist.stiffness.k_max,
                                         assist.impedance.fixture_damping_max);
    bounds.hand_force_max = config.safety.hand_force_max_N;
    bounds.hand_torque_max = config.safety.hand_torque_max_N_m;
    return true;
  }
};

// A command well inside every bound: a fixture 2 cm from MTMR's base-height handle.
suture_msgs_master_command_t valid_command(const Masters& m) {
  suture_msgs_master_command_t c{};
  c.arm = HAL_ARM_MTMR;
  c.mode = SUTURE_MSGS_MASTER_COMMAND_T_MODE_IMPEDANCE;
  const Vec3 base = m.arms.base_in_world[0].p;
  c.reference_position[0] = base.x();
  c.reference_position[1] = base.y() + 0.3;
  c.reference_position[2] = base.z() + 0.1;
  c.reference_orientation[0] = 1.0;
  c.reference_twist[0] = 0.05;
  c.stiffness = 200.0;
  c.stiffness_rate = 100.0;
  c.alpha_peak = 1.0;
  c.damping = 5.0;
  return c;
}


// MTMR at the middle of its joint ranges, at rest, its handle where the model puts it.
suture_msgs_master_state_t valid_state(Masters& m, int arm = HAL_ARM_MTMR) {
  suture_msgs_master_state_t s{};
  s.arm = static_cast<int8_t>(arm);
  const RobotModel& model = m.arms.model[arm];
  s.count = static_cast<int8_t>(model.dof);
  JointVector q(model.dof);
  for (int i = 0; i < model.dof; ++i) q[i] = s.position[i] = 0.5 * (model.position_min[i] + model.position_max[i]);
  forward_kinematics(model, m.arms.workspace[arm], q);
  const Pose tip = m.arms.base_in_world[arm] * frame_pose(model, m.arms.workspace[arm], m.arms.tip_frame[arm]);
  for (int k = 0; k < 3; ++k) s.pose_position[k] = tip.p[k];
  s.pose_orientation[0] = 1.0;
  s.gripper = s.position[model.dof - 1];
  s.hand_wrench[0] = 2.0;
  return s;
}


// Every double of a master_command_t except the orientation (whose form check comes first).
std::vector<double*> doubles_of(suture_msgs_master_command_t& c) {
  std::vector<double*> v;
  for (double& x : c.reference_position) v.push_back(&x);
  for (double& x : c.reference_twist) v.push_back(&x);
  for (double* x : {&c.stiffness, &c.stiffness_rate, &c.alpha_peak, &c.damping}) v.push_back(x);
  return v;
}
std::vector<double*> doubles_of(suture_msgs_master_state_t& s) {
  std::vector<double*> v;
  for (double* a : {s.position, s.velocity, s.effort}) {
    for (int i = 0; i < 8; ++i) v.push_back(a + i);
  }
  for (double& x : s.pose_position) v.push_back(&x);
  for (double& x : s.twist) v.push_back(&x);
  v.push_back(&s.gripper);
  for (double& x : s.hand_wrench) v.push_back(&x);
  return v;
}

}  // namespace

// ---------------------------------------------------------------- reach and speed closed forms

TEST(ReceivedBounds, PlanarArmReachAndTipSpeedsAreTheClosedForms) {
  RobotModel model;
  int tip = -1;
  ASSERT_TRUE(load_planar(&model, &tip));
  // Stretched out (q = 0) the tip is at l1 + l2: the bound is attained.
  EXPECT_NEAR(arm_reach(model, tip), kL1 + kL2, 1e-12);
  double linear = 0.0, angular = 0.0;
  const double vmax[kMaxJoints] = {kV1, kV2};
  tip_speed_bounds(model, tip, vmax, &linear, &angular);
  // Stretched out with both joints at full speed the same way: v = v1 (l1 + l2) + v2 l2.
  EXPECT_NEAR(linear, kV1 * (kL1 + kL2) + kV2 * kL2, 1e-12);
  EXPECT_NEAR(angular, kV1 + kV2, 1e-12);

  // The speed of that configuration, from the Jacobian, is the bound itself.
  ModelWorkspace ws;
  JointVector q = JointVector::Zero(2), qd(2);
  qd << kV1, kV2;
  forward_kinematics(model, ws, q);
  Jacobian J;
  frame_jacobian(model, ws, tip, JacobianFrame::kWorld, J);
  const Vec6 twist = J * qd;
  EXPECT_NEAR(twist.head<3>().norm(), linear, 1e-9);

  BoundsSettings s;
  s.joint_velocity_factor = 1.5;
  s.workspace_margin_m = 0.01;
  const double base[3] = {1.0, 2.0, 3.0};
  ArmBounds b;
  arm_bounds_from(model, tip, base, s, &b);
  EXPECT_NEAR(b.workspace.radius, kL1 + kL2 + 0.01, 1e-12);
  EXPECT_EQ(b.workspace.center[1], 2.0);
  EXPECT_NEAR(b.linear_speed_max, 1.5 * (kV1 * (kL1 + kL2) + kV2 * kL2), 1e-12);
  EXPECT_NEAR(b.velocity_max[1], 1.5 * kV2, 1e-12);
  EXPECT_NEAR(b.position_max[0], 3.0 + s.joint_position_tolerance_rad, 1e-12);
}

TEST(ReceivedBounds, NoMtmConfigurationLeavesItsWorkspaceOrOutrunsItsSpeedBound) {
  Masters m;
  std::string error;
  ASSERT_TRUE(m.load(&error)) << error;
  std::mt19937 rng(7);
  for (int arm = 0; arm < 2; ++arm) {
    const RobotModel& model = m.arms.model[arm];
    const ArmBounds& b = m.bounds.master[arm];
    const double reach = arm_reach(model, m.arms.tip_frame[arm]);
    double farthest = 0.0, fastest = 0.0;
    for (int k = 0; k < 3000; ++k) {
      JointVector q(model.dof), qd(model.dof);
      for (int i = 0; i < model.dof; ++i) {
        q[i] = std::uniform_real_distribution<double>(model.position_min[i], model.position_max[i])(rng);
        qd[i] = (rng() & 1 ? 1.0 : -1.0) * b.velocity_max[i];  // every joint at its bound
      }
      forward_kinematics(model, m.arms.workspace[arm], q);
      const Pose tip = frame_pose(model, m.arms.workspace[arm], m.arms.tip_frame[arm]);
      farthest = std::fmax(farthest, tip.p.norm());
      Jacobian J;
      frame_jacobian(model, m.arms.workspace[arm], m.arms.tip_frame[arm], JacobianFrame::kWorld, J);
      fastest = std::fmax(fastest, (J * qd).head<3>().norm());
    }
    EXPECT_LE(farthest, reach) << arm;
    EXPECT_GT(farthest, 0.5 * reach) << "the bound should not be loose by more than 2x";
    EXPECT_LE(fastest, b.linear_speed_max) << arm;
    EXPECT_NEAR(b.workspace.radius, reach + m.config.safety.workspace_margin_m, 1e-12);
  }
}

// ---------------------------------------------------------------- master_command_t field by field

TEST(ReceivedBounds, CommandFieldsJustInsideAndJustOutside) {
  Masters m;
  std::string error;
  ASSERT_TRUE(m.load(&error)) << error;
  // The bounds from the numbers they come from: the filter's K_p (/assist/stiffness_filter_gain_per_s),
  // k_min, k_max, the impedance's D_vf ceiling.
  const double gain = m.config.assist.stiffness_filter_gain_per_s;
  const StiffnessFilterParams filter;
  const ImpedanceParams impedance;
  const double k_max = filter.k_max, rate_max = gain * filter.k_max;
  const double alpha_max = 0.5 * gain * (filter.k_max / filter.k_min - 1.0);
  const double damping_max = impedance.fixture_damping_max;
  const double radius = m.bounds.master[0].workspace.radius;
  const Vec3 base = m.arms.base_in_world[0].p;
  const double up = 1.0 + 1e-9, down = 1.0 - 1e-9;

  struct Case {
    const char* field;
    double bound;
    void (*set)(suture_msgs_master_command_t&, double);
  };
  const Case cases[] = {
      {"stiffness", k_max, [](suture_msgs_master_command_t& c, double v) { c.stiffness = v; }},
      {"stiffness_rate", rate_max, [](suture_msgs_master_command_t& c, double v) { c.stiffness_rate = v; }},
      {"stiffness_rate", -rate_max, [](suture_msgs_master_command_t& c, double v) { c.stiffness_rate = v; }},
      {"alpha_peak", alpha_max, [](suture_msgs_master_command_t& c, double v) { c.alpha_peak = v; }},
      {"damping", damping_max, [](suture_msgs_master_command_t& c, double v) { c.damping = v; }},
      {"reference_twist linear", m.bounds.master[0].linear_speed_max,
       [](suture_msgs_master_command_t& c, double v) { c.reference_twist[0] = v; }},
      {"reference_twist angular", m.bounds.master[0].angular_speed_max,
       [](suture_msgs_master_command_t& c, double v) { c.reference_twist[5] = v; }},
  };
  for (const Case& k : cases) {
    suture_msgs_master_command_t c = valid_command(m);
    k.set(c, k.bound * down);
    EXPECT_TRUE(check_master_command(msgs::bounded_fields(c), m.bounds).ok) << k.field << " just inside";
    k.set(c, k.bound * up);
    const BoundViolation v = check_master_command(msgs::bounded_fields(c), m.bounds);
    ASSERT_FALSE(v.ok) << k.field << " just outside";
    EXPECT_STREQ(v.field, k.field);
    EXPECT_DOUBLE_EQ(v.value, v.norm ? std::fabs(k.bound * up) : k.bound * up) << k.field;  // a norm for the twists
    EXPECT_NEAR(k.bound < 0 ? v.min : v.max, k.bound, 1e-9 * std::fabs(k.bound)) << k.field;
  }
  // Negative stiffness or alpha: the form check's, but the bounds refuse them too.
  suture_msgs_master_command_t c = valid_command(m);
  c.stiffness = -1e-9;
  EXPECT_FALSE(check_master_command(msgs::bounded_fields(c), m.bounds).ok);

  // The reference: inside the ball about MTMR's base of radius reach + margin.
  c = valid_command(m);
  const Vec3 dir = Vec3(1.0, 2.0, -2.0) / 3.0;
  for (int k = 0; k < 3; ++k) c.reference_position[k] = base[k] + dir[k] * radius * down;
  EXPECT_TRUE(check_master_command(msgs::bounded_fields(c), m.bounds).ok);
  for (int k = 0; k < 3; ++k) c.reference_position[k] = base[k] + dir[k] * radius * up;
  BoundViolation v = check_master_command(msgs::bounded_fields(c), m.bounds);
  ASSERT_FALSE(v.ok);
  EXPECT_STREQ(v.field, "reference_position");
  EXPECT_TRUE(v.norm);
  EXPECT_NEAR(v.value, radius * up, 1e-9);
  // MTMR's reference measured from MTML's base would be another ball: each arm has its own.
  c = valid_command(m);
  c.arm = HAL_ARM_MTML;
  const Vec3 left = m.arms.base_in_world[1].p;
  for (int k = 0; k < 3; ++k) c.reference_position[k] = left[k] + dir[k] * radius * down;
  EXPECT_TRUE(check_master_command(msgs::bounded_fields(c), m.bounds).ok);

  // A far-away reference, and the message's text.
  c = valid_command(m);
  c.reference_position[0] = 25.0;
  v = check_master_command(msgs::bounded_fields(c), m.bounds);
  ASSERT_FALSE(v.ok);
  char text[160];
  format_violation(text, sizeof text, v);
  EXPECT_NE(std::string(text).find("|reference_position| = "), std::string::npos) << text;
  EXPECT_NE(std::string(text).find("m from the arm's base"), std::string::npos) << text;

  // Without a fixture (FREE, HOLD, DISABLED) the fixture fields must be 0; damping still bounded.
  c = valid_command(m);
  c.mode = SUTURE_MSGS_MASTER_COMMAND_T_MODE_FREE;
  EXPECT_FALSE(check_master_command(msgs::bounded_fields(c), m.bounds).ok);
  for (double& x : c.reference_position) x = 0.0;
  for (double& x : c.reference_twist) x = 0.0;
  c.stiffness = c.stiffness_rate = c.alpha_peak = 0.0;
  EXPECT_TRUE(check_master_command(msgs::bounded_fields(c), m.bounds).ok);
  c.damping = damping_max * up;
  EXPECT_FALSE(check_master_command(msgs::bounded_fields(c), m.bounds).ok);
}

TEST(ReceivedBounds, HugeAndNanInEveryDoubleOfACommandAreRefused) {
  Masters m;
  std::string error;
  ASSERT_TRUE(m.load(&error)) << error;
  for (const double bad : {1e300, -1e300, double(NAN), double(INFINITY)}) {
    for (int mode : {SUTURE_MSGS_MASTER_COMMAND_T_MODE_IMPEDANCE, SUTURE_MSGS_MASTER_COMMAND_T_MODE_FREE}) {
      suture_msgs_master_command_t base = valid_command(m);
      base.mode = static_cast<int8_t>(mode);
      if (mode != SUTURE_MSGS_MASTER_COMMAND_T_MODE_IMPEDANCE) {
        for (double* x : doubles_of(base)) *x = 0.0;
      }
      ASSERT_TRUE(check_master_command(msgs::bounded_fields(base), m.bounds).ok);
      const size_t n = doubles_of(base).size();
      for (size_t i = 0; i < n; ++i) {
        suture_msgs_master_command_t c = base;
        *doubles_of(c)[i] = bad;
        EXPECT_FALSE(check_master_command(msgs::bounded_fields(c), m.bounds).ok) << "double " << i << " = " << bad << " mode " << mode;
      }
    }
  }
}

// ---------------------------------------------------------------- master_state_t field by field

TEST(ReceivedBounds, StateFieldsJustInsideAndJustOutside) {
  Masters m;
  std::string error;
  ASSERT_TRUE(m.load(&error)) << error;
  const RobotModel& model = m.arms.model[0];
  const SafetyConfig& sc = m.config.safety;
  const double up = 1.0 + 1e-9, down = 1.0 - 1e-9;
  ASSERT_TRUE(check_master_state(msgs::bounded_fields(valid_state(m)), m.bounds).ok);
  for (int i = 0; i < model.dof; ++i) {
    // From the URDF and the configured tolerance and factors.
    const double hi = model.position_max[i] + sc.joint_position_tolerance_rad;
    const double lo = model.position_min[i] - sc.joint_position_tolerance_rad;
    const double vmax = sc.joint_velocity_factor * model.velocity_max[i];
    const double emax = sc.joint_effort_factor * model.effort_max[i];
    suture_msgs_master_state_t s = valid_state(m);
    s.position[i] = hi - 1e-9;
    if (i == model.dof - 1) s.gripper = s.position[i];
    EXPECT_TRUE(check_master_state(msgs::bounded_fields(s), m.bounds).ok) << "position " << i;
    s.position[i] = hi + 1e-9;
    BoundViolation v = check_master_state(msgs::bounded_fields(s), m.bounds);
    ASSERT_FALSE(v.ok) << "position " << i;
    EXPECT_STREQ(v.field, "position");
    EXPECT_EQ(v.index, i);
    EXPECT_DOUBLE_EQ(v.max, hi);
    s = valid_state(m);
    s.position[i] = lo - 1e-9;
    EXPECT_FALSE(check_master_state(msgs::bounded_fields(s), m.bounds).ok) << "position " << i << " low";

    s = valid_state(m);
    s.velocity[i] = -vmax * down;
    EXPECT_TRUE(check_master_state(msgs::bounded_fields(s), m.bounds).ok) << "velocity " << i;
    s.velocity[i] = -vmax * up;
    v = check_master_state(msgs::bounded_fields(s), m.bounds);
    ASSERT_FALSE(v.ok);
    EXPECT_STREQ(v.field, "velocity");
    EXPECT_NEAR(v.min, -vmax, 1e-12);

    s = valid_state(m);
    s.effort[i] = emax * down;
    EXPECT_TRUE(check_master_state(msgs::bounded_fields(s), m.bounds).ok) << "effort " << i;
    s.effort[i] = emax * up;
    v = check_master_state(msgs::bounded_fields(s), m.bounds);
    ASSERT_FALSE(v.ok);
    EXPECT_STREQ(v.field, "effort");
  }
  // The hand wrench: |f| and |t| against /safety/hand_force_max_N and hand_torque_max_N_m.
  suture_msgs_master_state_t s = valid_state(m);
  s.hand_wrench[0] = 0.6 * sc.hand_force_max_N * down;
  s.hand_wrench[1] = 0.8 * sc.hand_force_max_N * down;
  EXPECT_TRUE(check_master_state(msgs::bounded_fields(s), m.bounds).ok);
  s.hand_wrench[0] = 0.6 * sc.hand_force_max_N * up;
  s.hand_wrench[1] = 0.8 * sc.hand_force_max_N * up;
  EXPECT_STREQ(check_master_state(msgs::bounded_fields(s), m.bounds).field, "hand_wrench force");
  s = valid_state(m);
  s.hand_wrench[4] = sc.hand_torque_max_N_m * up;
  EXPECT_STREQ(check_master_state(msgs::bounded_fields(s), m.bounds).field, "hand_wrench torque");
  // The handle's position: the same ball as the references.
  s = valid_state(m);
  const Vec3 base = m.arms.base_in_world[0].p;
  const double radius = m.bounds.master[0].workspace.radius;
  s.pose_position[0] = base.x();
  s.pose_position[1] = base.y();
  s.pose_position[2] = base.z() - radius * down;
  EXPECT_TRUE(check_master_state(msgs::bounded_fields(s), m.bounds).ok);
  s.pose_position[2] = base.z() - radius * up;
  EXPECT_STREQ(check_master_state(msgs::bounded_fields(s), m.bounds).field, "pose_position");
  // Twists: the tip-speed bounds.
  s = valid_state(m);
  s.twist[2] = m.bounds.master[0].linear_speed_max * up;
  EXPECT_STREQ(check_master_state(msgs::bounded_fields(s), m.bounds).field, "twist linear");
  // Entries past count carry nothing.
  s = valid_state(m);
  s.count = 6;
  s.position[6] = s.position[7] = 0.0;
  s.gripper = 0.0;
  EXPECT_TRUE(check_master_state(msgs::bounded_fields(s), m.bounds).ok);
  s.velocity[7] = 1e-3;
  EXPECT_FALSE(check_master_state(msgs::bounded_fields(s), m.bounds).ok);
}

TEST(ReceivedBounds, HugeAndNanInEveryDoubleOfAStateAreRefused) {
  Masters m;
  std::string error;
  ASSERT_TRUE(m.load(&error)) << error;
  for (const double bad : {1e300, -1e300, double(NAN), double(INFINITY)}) {
    for (int arm = 0; arm < 2; ++arm) {
      suture_msgs_master_state_t base = valid_state(m, arm);
      ASSERT_TRUE(check_master_state(msgs::bounded_fields(base), m.bounds).ok);
      const size_t n = doubles_of(base).size();
      for (size_t i = 0; i < n; ++i) {
        suture_msgs_master_state_t s = base;
        *doubles_of(s)[i] = bad;
        EXPECT_FALSE(check_master_state(msgs::bounded_fields(s), m.bounds).ok) << "double " << i << " = " << bad;
      }
      // Every double at once (the orientation stays a unit quaternion, or the form check refuses it first).
      suture_msgs_master_state_t s = base;
      for (double* x : doubles_of(s)) *x = bad;
      EXPECT_FALSE(check_master_state(msgs::bounded_fields(s), m.bounds).ok);
    }
  }
}

// ---------------------------------------------------------------- through a subscriber

TEST(ReceivedBounds, SubscribersRejectCountAndReportOutOfBoundsMessages) {
  Masters m;
  std::string error;
  ASSERT_TRUE(m.load(&error)) << error;
  msgs::Bus bus;
  ASSERT_TRUE(bus.open("memq://", &error)) << error;
  struct Log {
    std::vector<msgs::RejectReport> reports;
    static void on(void* self, const msgs::RejectReport& r) { static_cast<Log*>(self)->reports.push_back(r); }
  } log;
  log.reports.reserve(16);  // the handler's push_back must not be what the count below sees
  msgs::SubscriberSettings settings;
  settings.bounds = &m.bounds;
  settings.expected_arm = HAL_ARM_MTMR;
  settings.on_reject = Log::on;
  settings.reject_context = &log;
  msgs::Subscriber<suture_msgs_master_command_t> sub;
  ASSERT_TRUE(sub.subscribe(bus, msgs::channel::servo_cf(0), settings, nullptr, nullptr, &error)) << error;
  msgs::Publisher<suture_msgs_master_command_t> encoder;
  ASSERT_TRUE(encoder.open(bus, "test/encoder", &error)) << error;

  suture_msgs_master_command_t c = valid_command(m);
  c.sequence = 0;
  c.timestamp_ns = 1;
  int n = encoder.encode_only(c);
  EXPECT_TRUE(sub.deliver(encoder.encoded(), n));
  c.stiffness = 1e300;
  c.sequence = 1;
  n = encoder.encode_only(c);
  EXPECT_FALSE(sub.deliver(encoder.encoded(), n));
  EXPECT_EQ(sub.latest().stiffness, 200.0) << "the last valid command stays";
  EXPECT_EQ(sub.counters().count(msgs::Reject::kOutOfBounds), 1u);
  EXPECT_EQ(sub.counters().rejected, 1u);
  ASSERT_EQ(log.reports.size(), 1u);
  EXPECT_STREQ(log.reports[0].channel, "MTMR/servo_cf");
  EXPECT_STREQ(log.reports[0].bound.field, "stiffness");
  EXPECT_EQ(log.reports[0].bound.value, 1e300);
  char text[97];
  msgs::describe_rejects(text, sizeof text, log.reports[0].channel, 1, msgs::cause_of(log.reports[0]));
  EXPECT_STREQ(text, "MTMR/servo_cf: 1 rejected (out_of_bounds: stiffness = 1e+300 outside [0, 1000] N/m)");
  // A rejected message did not advance the sequence; the next valid one is accepted.
  c.stiffness = 150.0;
  n = encoder.encode_only(c);
  EXPECT_TRUE(sub.deliver(encoder.encoded(), n));

  // Without bounds the same subscriber type checks form only (tools, logs): 1e300 passes.
  msgs::Subscriber<suture_msgs_master_command_t> form_only;
  ASSERT_TRUE(form_only.subscribe(bus, "test/form_only", msgs::SubscriberSettings{}, nullptr, nullptr, &error));
  c.stiffness = 1e300;
  n = encoder.encode_only(c);
  EXPECT_TRUE(form_only.deliver(encoder.encoded(), n));

  // Checking allocates nothing.
  c.sequence = 10;
  n = encoder.encode_only(c);
  const test_support::AllocationScope scope;
  EXPECT_FALSE(sub.deliver(encoder.encoded(), n));
  if (test_support::allocation_counting_active()) {
    EXPECT_EQ(scope.allocations(), 0u);
  }
}

// ---------------------------------------------------------------- joint-limit guard

TEST(JointLimitGuard, RefusesOnlyWhatPushesALimitedJointOutwards) {
  RobotModel model;
  int tip = -1;
  ASSERT_TRUE(load_planar(&model, &tip));
  JointGuardSettings s;
  s.limit_margin_rad = 0.02;
  JointVector q(2), tau = JointVector::Zero(2), drive = JointVector::Zero(2);
  q << 3.0 - 0.01, 0.0;  // joint 0 inside the margin of its upper limit (3 rad)
  drive << 0.1, 0.0;
  JointGuardVerdict v = check_joint_command(model, q, tau, drive, s);
  ASSERT_FALSE(v.ok);
  EXPECT_EQ(v.joint, 0);
  EXPECT_STREQ(v.what, "pushes past upper limit");
  char text[96];
  format_joint_verdict(text, sizeof text, model, v);
  EXPECT_STREQ(text, "joint 0 j1 q=2.99 limit 3: pushes past upper limit (0.1)");
  drive[0] = -0.1;  // away from the limit
  EXPECT_TRUE(check_joint_command(model, q, tau, drive, s).ok);
  q[0] = 3.0 - 0.03;  // outside the margin
  drive[0] = 0.1;
  EXPECT_TRUE(check_joint_command(model, q, tau, drive, s).ok);
  q << 0.0, -3.0 - 0.05;  // past the lower limit, pushed further
  drive << 0.0, -1e-6;
  EXPECT_STREQ(check_joint_command(model, q, tau, drive, s).what, "pushes past lower limit");
  // Torques: not finite, or beyond the URDF effort (1 N m here).
  q << 0.0, 0.0;
  drive.setZero();
  tau << NAN, 0.0;
  EXPECT_STREQ(check_joint_command(model, q, tau, drive, s).what, "torque not finite");
  tau << 0.0, 1.0 + 1e-9;
  EXPECT_STREQ(check_joint_command(model, q, tau, drive, s).what, "torque beyond effort limit");
  tau << 0.0, 1.0;
  EXPECT_TRUE(check_joint_command(model, q, tau, drive, s).ok);
}
