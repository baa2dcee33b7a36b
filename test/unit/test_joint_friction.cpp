// The one joint friction model (core/model/joint_friction.h) against its closed form, its
// derivative against central finite differences, the URDF nominal it builds, and the
// identified-friction file (core/model/friction_file.h).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "core/model/friction_file.h"
#include "app/run_config.h"
#include "core/model/joint_friction.h"
#include "core/model/urdf_loader.h"
#include "core/robot/arm_set.h"

namespace {

using suture::ArmFriction;
using suture::JointFriction;

TEST(JointFriction, MatchesTheClosedFormAtKnownPoints) {
  const JointFriction f{0.3, 0.5, 0.001};
  // tanh(1) = 0.76159415595576489, tanh(3) = 0.99505475368673045 (tabulated, not computed here).
  EXPECT_NEAR(suture::friction_torque(f, 0.001), 0.5 * 0.001 + 0.3 * 0.76159415595576489, 1e-15);
  EXPECT_NEAR(suture::friction_torque(f, -0.003), -(0.5 * 0.003 + 0.3 * 0.99505475368673045), 1e-15);
  EXPECT_EQ(suture::friction_torque(f, 0.0), 0.0);
  // Far beyond the width the Coulomb term is saturated: F sign(qd) + b qd.
  EXPECT_NEAR(suture::friction_torque(f, 0.2), 0.3 + 0.5 * 0.2, 1e-15);
  EXPECT_NEAR(suture::friction_torque(f, -0.2), -0.3 - 0.5 * 0.2, 1e-15);
}

TEST(JointFriction, DerivativeMatchesFiniteDifferences) {
  const JointFriction cases[] = {{0.3, 0.5, 0.001}, {0.05, 0.05, 0.01}, {0.002, 2e-5, 0.01}, {0.0, 1.0, 0.02}};
  for (const JointFriction& f : cases) {
    for (double qd : {-0.05, -0.004, -0.0007, 0.0, 0.0003, 0.002, 0.01, 0.3}) {
      const double h = 1e-6 * f.velocity_width;
      const double fd = (suture::friction_torque(f, qd + h) - suture::friction_torque(f, qd - h)) / (2.0 * h);
      const double analytic = suture::friction_torque_derivative(f, qd);
      double both_slope = 0.0;
      EXPECT_EQ(suture::friction_torque(f, qd, &both_slope), suture::friction_torque(f, qd));
      EXPECT_EQ(both_slope, analytic);
      EXPECT_NEAR(analytic, fd, 1e-6 * std::fabs(fd) + 1e-9) << "F " << f.coulomb << " b " << f.viscous << " w "
                                                               << f.velocity_width << " qd " << qd;
    }
  }
  // At rest the slope is b + F / w: the stiffness the implicit integrator must take.
  EXPECT_NEAR(suture::friction_torque_derivative({0.3, 0.5, 0.001}, 0.0), 0.5 + 300.0, 1e-12);
}

TEST(JointFriction, NominalIsTheUrdfDynamicsWithTheCallersWidths) {
  suture::RobotModel model;
  suture::LoadError error;
  const std::string path = std::string(SUTURE_SOURCE_DIR) + "/config/urdf/psm_lnd.urdf";
  ASSERT_TRUE(suture::load_urdf(path.c_str(), &model, &error)) << error.message;
  const ArmFriction f = suture::nominal_friction(model, 0.02, 0.003);
  ASSERT_EQ(f.dof, model.dof);
  // psm_lnd.urdf: insertion (joint 2) <dynamics damping="0.5" friction="0.3"/>, prismatic.
  EXPECT_EQ(model.type[2], suture::JointType::kPrismatic);
  EXPECT_EQ(f.joint[2].coulomb, 0.3);
  EXPECT_EQ(f.joint[2].viscous, 0.5);
  EXPECT_EQ(f.joint[2].velocity_width, 0.003);
  EXPECT_EQ(f.joint[0].coulomb, 0.05);
  EXPECT_EQ(f.joint[0].velocity_width, 0.02);

  suture::JointVector qd = suture::JointVector::Zero(model.dof);
  qd[2] = 0.003;
  suture::JointVector effort = suture::JointVector::Constant(model.dof, 1.0);
  suture::subtract_friction(f, qd, effort);
  EXPECT_NEAR(effort[2], 1.0 - (0.5 * 0.003 + 0.3 * 0.76159415595576489), 1e-15);
  EXPECT_EQ(effort[0], 1.0);
}

}  // namespace

namespace {

std::string write_temp(const char* name, const std::string& text) {
  const std::string path = std::string("/tmp/") + name;
  FILE* f = std::fopen(path.c_str(), "w");
  std::fputs(text.c_str(), f);
  std::fclose(f);
  return path;
}

const char* const kNames[suture::kFrictionFileArms] = {"MTMR", "MTML", "PSM1", "PSM2"};

TEST(FrictionFile, RoundTripsTheIdentifiedValues) {
  suture::FrictionFileEntry arms[suture::kFrictionFileArms];
  arms[2].present = true;
  arms[2].friction.dof = 2;
  arms[2].friction.joint[0] = {0.065, 0.035, 0.0099};
  arms[2].friction.joint[1] = {0.39, 0.35, 0.001};
  std::string error;
  const std::string path = "/tmp/test_joint_friction_roundtrip.json";
  ASSERT_TRUE(suture::write_friction_file(path.c_str(), arms, kNames, &error)) << error;
  suture::FrictionFileEntry back[suture::kFrictionFileArms];
  ASSERT_TRUE(suture::read_friction_file(path.c_str(), kNames, back, &error)) << error;
  EXPECT_FALSE(back[0].present);
  ASSERT_TRUE(back[2].present);
  ASSERT_EQ(back[2].friction.dof, 2);
  EXPECT_EQ(back[2].friction.joint[1].coulomb, 0.39);
  EXPECT_EQ(back[2].friction.joint[1].viscous, 0.35);
  EXPECT_EQ(back[2].friction.joint[1].velocity_width, 0.001);
}

TEST(FrictionFile, NamesTheFileAndTheEntryOfABadValue) {
  suture::FrictionFileEntry arms[suture::kFrictionFileArms];
  std::string error;
  const std::string zero_width = write_temp(
      "test_joint_friction_bad.json",
      R"({"arms": {"PSM1": [{"coulomb": 0.1, "viscous": 0.1, "velocity_width": 0.01},
                            {"coulomb": 0.1, "viscous": 0.1, "velocity_width": 0}]}})");
  EXPECT_FALSE(suture::read_friction_file(zero_width.c_str(), kNames, arms, &error));
  EXPECT_EQ(error, zero_width + ": /arms/PSM1/1/velocity_width: must be a finite number > 0, got 0");
  const std::string unknown_arm = write_temp("test_joint_friction_arm.json", R"({"arms": {"PSM3": []}})");
  EXPECT_FALSE(suture::read_friction_file(unknown_arm.c_str(), kNames, arms, &error));
  EXPECT_EQ(error, unknown_arm + ": /arms/PSM3: unknown arm");
  const std::string negative = write_temp(
      "test_joint_friction_neg.json", R"({"arms": {"MTML": [{"coulomb": -0.1, "viscous": 0.1, "velocity_width": 0.01}]}})");
  EXPECT_FALSE(suture::read_friction_file(negative.c_str(), kNames, arms, &error));
  EXPECT_EQ(error, negative + ": /arms/MTML/0/coulomb: must be a finite number >= 0, got -0.1");
  EXPECT_FALSE(arms[1].present);  // nothing is taken from a rejected entry
}

// The controller's friction (ArmSet::friction): the URDF nominal with /assist/friction's widths,
// or the identified file's values for the arms it names.
TEST(FrictionFile, LoadArmSetTakesTheFileForTheArmsItNames) {
  const std::string urdf = std::string(SUTURE_SOURCE_DIR) + "/config/urdf/";
  const std::string file = write_temp(
      "test_joint_friction_psm2.json",
      R"({"arms": {"PSM2": [{"coulomb": 0.07, "viscous": 0.03, "velocity_width": 0.011},
        {"coulomb": 0.04, "viscous": 0.06, "velocity_width": 0.012},
        {"coulomb": 0.39, "viscous": 0.35, "velocity_width": 0.0011},
        {"coulomb": 0.001, "viscous": 3e-5, "velocity_width": 0.01},
        {"coulomb": 0.001, "viscous": 3e-5, "velocity_width": 0.01},
        {"coulomb": 0.001, "viscous": 3e-5, "velocity_width": 0.01},
        {"coulomb": 0.001, "viscous": 3e-5, "velocity_width": 0.01}]}})");
  const std::string text = R"({"arms": {"MTMR": {"present": false}, "MTML": {"present": false},
      "PSM1": {"urdf": ")" + urdf + R"(psm_lnd.urdf"}, "PSM2": {"urdf": ")" + urdf + R"(psm_lnd.urdf"}},
      "assist": {"friction": {"width_prismatic_m_per_s": 0.002, "file": ")" + file + R"("}}})";
  static suture::RunConfig config;
  suture::ConfigErrors errors;
  ASSERT_TRUE(suture::parse_config_text(text.c_str(), "test.json", nullptr, &config, &errors))
      << (errors.empty() ? "" : errors.messages[0]);
  static suture::ArmSet arms;
  std::string error;
  ASSERT_TRUE(suture::load_arm_set(config, &arms, &error)) << error;
  // PSM1: the URDF's insertion friction with the configured prismatic width.
  EXPECT_EQ(arms.friction[2].joint[2].coulomb, 0.3);
  EXPECT_EQ(arms.friction[2].joint[2].velocity_width, 0.002);
  EXPECT_EQ(arms.friction[2].joint[0].velocity_width, 0.01);
  // PSM2: the file's.
  EXPECT_EQ(arms.friction[3].joint[2].coulomb, 0.39);
  EXPECT_EQ(arms.friction[3].joint[2].velocity_width, 0.0011);
  EXPECT_EQ(arms.friction[3].joint[0].viscous, 0.03);
}

}  // namespace
