// Checks the generated robot URDFs (config/urdf/, written by tools/gen_urdf.py) against the dVRK
// DH tables: urdfdom's check_urdf accepts them, suture::load_urdf reads back the expected joints
// and limits, and forward kinematics of the tip frame agrees with an independent DH product
// written here from the same numbers.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <ostream>
#include <random>
#include <string>
#include <vector>

#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/model.h"
#include "core/model/urdf_loader.h"

namespace {

using Eigen::Matrix4d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kFkTolerance = 1e-9;
constexpr int kRandomConfigurations = 500;

enum class DhConvention {
  kModified,  // Craig: T = RotX(alpha) TransX(a) RotZ(theta) TransZ(d)
  kStandard,  // T = RotZ(theta) TransZ(d) TransX(a) RotX(alpha)
};

struct DhRow {
  double alpha;
  double a;
  double d;             // constant part of d (the d offset for a prismatic joint)
  double theta_offset;  // constant part of theta
  bool prismatic;
};

struct JointSpec {
  const char* name;
  double lower;
  double upper;
  double effort;
  bool prismatic;
};

struct ArmSpec {
  const char* label;      // gtest parameter name
  const char* file;       // below SUTURE_SOURCE_DIR
  const char* base_link;
  const char* tip_frame;
  const char* tip_parent;  // moving link the tip frame hangs from
  DhConvention convention;
  std::vector<DhRow> rows;        // one per kinematic joint (the tool joint excluded)
  std::vector<JointSpec> joints;  // every moving joint in chain order, tool joint last
  Matrix4d tip_offset;            // applied after the last DH row
};

Matrix4d rot_x(double t) {
  Matrix4d T = Matrix4d::Identity();
  T(1, 1) = std::cos(t);
  T(1, 2) = -std::sin(t);
  T(2, 1) = std::sin(t);
  T(2, 2) = std::cos(t);
  return T;
}

Matrix4d rot_z(double t) {
  Matrix4d T = Matrix4d::Identity();
  T(0, 0) = std::cos(t);
  T(0, 1) = -std::sin(t);
  T(1, 0) = std::sin(t);
  T(1, 1) = std::cos(t);
  return T;
}

Matrix4d trans_x(double x) {
  Matrix4d T = Matrix4d::Identity();
  T(0, 3) = x;
  return T;
}

Matrix4d trans_z(double z) {
  Matrix4d T = Matrix4d::Identity();
  T(2, 3) = z;
  return T;
}

// The tip pose in the base from the DH table alone; q may be longer than rows (tool joint ignored).
Matrix4d dh_tip_pose(const ArmSpec& arm, const suture::JointVector& q) {
  Matrix4d T = Matrix4d::Identity();
  for (size_t i = 0; i < arm.rows.size(); ++i) {
    const DhRow& r = arm.rows[i];
    const double theta = r.theta_offset + (r.prismatic ? 0.0 : q[static_cast<int>(i)]);
    const double d = r.d + (r.prismatic ? q[static_cast<int>(i)] : 0.0);
    if (arm.convention == DhConvention::kModified) {
      T = T * rot_x(r.alpha) * trans_x(r.a) * rot_z(theta) * trans_z(d);
    } else {
      T = T * rot_z(theta) * trans_z(d) * trans_x(r.a) * rot_x(r.alpha);
    }
  }
  return T * arm.tip_offset;
}

ArmSpec psm_spec() {
  ArmSpec arm;
  arm.label = "psm_lnd";
  arm.file = "/config/urdf/psm_lnd.urdf";
  arm.base_link = "psm_base";
  arm.tip_frame = "tool_tip";
  arm.tip_parent = "outer_wrist_yaw";
  arm.convention = DhConvention::kModified;
  //          alpha       a       d        theta offset  prismatic
  arm.rows = {{kPi / 2, 0.0, 0.0, kPi / 2, false},
              {-kPi / 2, 0.0, 0.0, -kPi / 2, false},
              {kPi / 2, 0.0, -0.4318, 0.0, true},
              {0.0, 0.0, 0.4162, 0.0, false},
              {-kPi / 2, 0.0, 0.0, -kPi / 2, false},
              {-kPi / 2, 0.0091, 0.0, -kPi / 2, false}};
  arm.joints = {{"outer_yaw", -1.588, 1.588, 3.316, false},
                {"outer_pitch", -0.925, 0.925, 3.316, false},
                {"outer_insertion", 0.0, 0.24, 9.878, true},
                {"outer_roll", -4.538, 4.538, 0.3, false},
                {"outer_wrist_pitch", -1.396, 1.396, 0.3, false},
                {"outer_wrist_yaw", -1.396, 1.396, 0.3, false},
                {"jaw", -0.698, 1.396, 0.3, false}};
  arm.tip_offset = Matrix4d::Identity();
  arm.tip_offset.topLeftCorner<3, 3>() << 0, -1, 0, 0, 0, 1, -1, 0, 0;
  return arm;
}

ArmSpec mtm_spec(bool right) {
  ArmSpec arm;
  arm.label = right ? "mtmr" : "mtml";
  arm.file = right ? "/config/urdf/mtmr.urdf" : "/config/urdf/mtml.urdf";
  arm.base_link = "mtm_base";
  arm.tip_frame = "handle";
  arm.tip_parent = "wrist_roll";
  arm.convention = DhConvention::kStandard;
  //          alpha       a        d       theta offset  prismatic
  arm.rows = {{kPi / 2, 0.0, 0.0, -kPi / 2, false},
              {0.0, 0.2794, 0.0, -kPi / 2, false},
              {-kPi / 2, 0.3645, 0.0, kPi / 2, false},
              {kPi / 2, 0.0, 0.1506, 0.0, false},
              {-kPi / 2, 0.0, 0.0, 0.0, false},
              {kPi / 2, 0.0, 0.0, -kPi / 2, false},
              {0.0, 0.0, 0.0, kPi / 2, false}};
  const double yaw_lo = right ? -65.0 : -40.0, yaw_hi = right ? 40.0 : 65.0;
  const double platform_lo = right ? -70.0 : -200.0, platform_hi = right ? 230.0 : 90.0;
  arm.joints = {{"outer_yaw", yaw_lo * kDeg, yaw_hi * kDeg, 1.86, false},
                {"shoulder_pitch", -15.0 * kDeg, 50.0 * kDeg, 3.22, false},
                {"elbow_pitch", -50.0 * kDeg, 35.0 * kDeg, 1.96, false},
                {"wrist_platform", platform_lo * kDeg, platform_hi * kDeg, 0.31, false},
                {"wrist_pitch", -90.0 * kDeg, 180.0 * kDeg, 0.097, false},
                {"wrist_yaw", -45.0 * kDeg, 45.0 * kDeg, 0.097, false},
                {"wrist_roll", -480.0 * kDeg, 450.0 * kDeg, 0.023, false},
                {"gripper", 0.0, 1.0, -1.0, false}};  // gripper effort: any positive value
  arm.tip_offset = Matrix4d::Identity();
  return arm;
}

// Keeps gtest from dumping the parameter's bytes in failure messages.
void PrintTo(const ArmSpec& arm, std::ostream* os) { *os << arm.label; }

std::string source_path(const char* relative) { return std::string(SUTURE_SOURCE_DIR) + relative; }

class UrdfModelTest : public ::testing::TestWithParam<ArmSpec> {
 protected:
  void SetUp() override {
    const ArmSpec& arm = GetParam();
    suture::LoadError error;
    loaded_ = suture::load_urdf(source_path(arm.file).c_str(), &model_, &error);
    ASSERT_TRUE(loaded_) << error.message;
    tip_ = suture::find_frame(model_, arm.tip_frame);
    ASSERT_GE(tip_, 0) << "no frame '" << arm.tip_frame << "'";
  }

  suture::JointVector random_configuration(std::mt19937_64& rng) const {
    suture::JointVector q(model_.dof);
    for (int i = 0; i < model_.dof; ++i) {
      std::uniform_real_distribution<double> u(model_.position_min[i], model_.position_max[i]);
      q[i] = u(rng);
    }
    return q;
  }

  bool loaded_ = false;
  suture::RobotModel model_;
  suture::ModelWorkspace ws_;
  int tip_ = -1;
};

TEST_P(UrdfModelTest, CheckUrdfAcceptsFile) {
  const std::string cmd = "check_urdf '" + source_path(GetParam().file) + "' >/dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_NE(status, -1) << "could not run: " << cmd;
  ASSERT_TRUE(WIFEXITED(status)) << cmd;
  EXPECT_EQ(WEXITSTATUS(status), 0) << cmd << " (127 means check_urdf is not on PATH)";
}

TEST_P(UrdfModelTest, JointsNamesOrderAndLimitsMatchTheTable) {
  const ArmSpec& arm = GetParam();
  EXPECT_STREQ(model_.base_link, arm.base_link);
  ASSERT_EQ(model_.dof, static_cast<int>(arm.joints.size()));
  ASSERT_EQ(model_.dof, static_cast<int>(arm.rows.size()) + 1);
  for (int i = 0; i < model_.dof; ++i) {
    const JointSpec& j = arm.joints[static_cast<size_t>(i)];
    SCOPED_TRACE(j.name);
    EXPECT_STREQ(model_.joint_name[i], j.name);
    EXPECT_EQ(suture::find_joint(model_, j.name), i);
    EXPECT_EQ(model_.type[i], j.prismatic ? suture::JointType::kPrismatic : suture::JointType::kRevolute);
    EXPECT_NEAR(model_.position_min[i], j.lower, 1e-12);
    EXPECT_NEAR(model_.position_max[i], j.upper, 1e-12);
    if (j.effort > 0) {
      EXPECT_NEAR(model_.effort_max[i], j.effort, 1e-12);
    } else {
      EXPECT_GT(model_.effort_max[i], 0.0);
    }
    EXPECT_TRUE(std::isfinite(model_.effort_max[i]));
    EXPECT_GT(model_.velocity_max[i], 0.0);
    EXPECT_TRUE(std::isfinite(model_.velocity_max[i]));
    EXPECT_GT(model_.damping[i], 0.0);
    EXPECT_GT(model_.friction[i], 0.0);
  }
  // The tip frame is fixed to the last kinematic link, not to the tool (jaw/gripper) link.
  const int tip_parent = suture::find_joint(model_, arm.tip_parent);
  ASSERT_GE(tip_parent, 0);
  EXPECT_EQ(tip_parent, model_.dof - 2);
  EXPECT_EQ(model_.frame[tip_].body, tip_parent);
  EXPECT_GE(suture::find_frame(model_, arm.base_link), 0);
  EXPECT_GE(suture::find_frame(model_, arm.joints.back().name), 0);  // the tool link
}

TEST_P(UrdfModelTest, TipPoseMatchesIndependentDh) {
  const ArmSpec& arm = GetParam();
  std::mt19937_64 rng(0x5eed + model_.dof);
  double worst_rotation = 0.0, worst_position = 0.0;
  for (int n = 0; n < kRandomConfigurations; ++n) {
    const suture::JointVector q = random_configuration(rng);
    suture::forward_kinematics(model_, ws_, q);
    const suture::Pose pose = suture::frame_pose(model_, ws_, tip_);
    const Matrix4d expected = dh_tip_pose(arm, q);
    const double rotation_error = (pose.R - expected.topLeftCorner<3, 3>()).cwiseAbs().maxCoeff();
    const double position_error = (pose.p - expected.topRightCorner<3, 1>()).cwiseAbs().maxCoeff();
    worst_rotation = std::max(worst_rotation, rotation_error);
    worst_position = std::max(worst_position, position_error);
    if (rotation_error > kFkTolerance || position_error > kFkTolerance) {
      ADD_FAILURE() << "configuration " << n << " q = " << q.transpose() << "\nrotation error "
                    << rotation_error << ", position error " << position_error << "\nmodel:\n"
                    << pose.matrix() << "\nDH:\n"
                    << expected;
      break;
    }
  }
  EXPECT_LE(worst_rotation, kFkTolerance);
  EXPECT_LE(worst_position, kFkTolerance);
  // The DH product is not trivially satisfied: at q = 0 the tip is away from the base origin.
  const suture::JointVector zero = suture::JointVector::Zero(model_.dof);
  suture::forward_kinematics(model_, ws_, zero);
  EXPECT_GT(suture::frame_pose(model_, ws_, tip_).p.norm(), 1e-3);
}

TEST_P(UrdfModelTest, ToolJointDoesNotMoveTheTip) {
  const ArmSpec& arm = GetParam();
  const int tool = model_.dof - 1;
  const int tool_link = suture::find_frame(model_, arm.joints.back().name);
  ASSERT_GE(tool_link, 0);
  std::mt19937_64 rng(0x7001);
  for (int n = 0; n < 50; ++n) {
    suture::JointVector q = random_configuration(rng);
    q[tool] = model_.position_min[tool];
    suture::forward_kinematics(model_, ws_, q);
    const suture::Pose tip_a = suture::frame_pose(model_, ws_, tip_);
    const suture::Pose link_a = suture::frame_pose(model_, ws_, tool_link);
    suture::Jacobian J;
    suture::frame_jacobian(model_, ws_, tip_, suture::JacobianFrame::kWorld, J);
    EXPECT_EQ(J.col(tool).cwiseAbs().maxCoeff(), 0.0);

    q[tool] = model_.position_max[tool];
    suture::forward_kinematics(model_, ws_, q);
    const suture::Pose tip_b = suture::frame_pose(model_, ws_, tip_);
    const suture::Pose link_b = suture::frame_pose(model_, ws_, tool_link);
    EXPECT_LE((tip_a.R - tip_b.R).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LE((tip_a.p - tip_b.p).cwiseAbs().maxCoeff(), 1e-15);
    // ...while the tool link itself does turn.
    EXPECT_GT((link_a.R - link_b.R).cwiseAbs().maxCoeff(), 0.1);
  }
}

TEST_P(UrdfModelTest, InertialsArePhysicallyConsistent) {
  for (int i = 0; i < model_.dof; ++i) {
    SCOPED_TRACE(model_.joint_name[i]);
    const suture::BodyInertia& b = model_.body[i];
    EXPECT_GT(b.mass, 0.0);
    EXPECT_LT(b.mass, 3.0);
    EXPECT_GT(b.com.norm(), 1e-4) << "centre of mass at the joint origin";
    const suture::Mat3& I = b.inertia_about_com;
    EXPECT_LE((I - I.transpose()).cwiseAbs().maxCoeff(), 1e-15);
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<suture::Mat3>(I).eigenvalues();  // ascending
    EXPECT_GT(ev[0], 0.0);
    EXPECT_GE(ev[0] + ev[1], ev[2] * (1.0 - 1e-9)) << "triangle inequality";
  }
}

// The guessed inertials must leave the arms able to hold themselves: with the model's gravity
// (-z of the base) the gravity torque of every joint stays under half its effort limit, and it
// is not negligible either (the inertials are meant to make gravity compensation non-trivial).
TEST_P(UrdfModelTest, GravityLoadFitsWithinEffortLimits) {
  std::mt19937_64 rng(0x96a7);
  double worst_ratio[suture::kMaxJoints] = {};
  for (int n = 0; n < kRandomConfigurations; ++n) {
    const suture::JointVector q = random_configuration(rng);
    suture::JointVector g;
    suture::gravity_torques(model_, ws_, q, g);
    ASSERT_EQ(g.size(), model_.dof);
    for (int i = 0; i < model_.dof; ++i) {
      worst_ratio[i] = std::max(worst_ratio[i], std::abs(g[i]) / model_.effort_max[i]);
    }
  }
  double largest = 0.0;
  for (int i = 0; i < model_.dof; ++i) {
    EXPECT_LE(worst_ratio[i], 0.5) << model_.joint_name[i] << ": gravity needs " << 100.0 * worst_ratio[i]
                                   << " % of the effort limit";
    largest = std::max(largest, worst_ratio[i]);
  }
  EXPECT_GT(largest, 0.1) << "gravity is negligible everywhere";
}

std::string arm_label(const ::testing::TestParamInfo<ArmSpec>& param_info) { return param_info.param.label; }

INSTANTIATE_TEST_SUITE_P(Arms, UrdfModelTest, ::testing::Values(psm_spec(), mtm_spec(true), mtm_spec(false)),
                         arm_label);

}  // namespace
