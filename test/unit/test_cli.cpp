// The `suture` program as a user runs it: exit codes, error lines, and the numbers of
// `suture model ... --json` against the library's own functions.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>

#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/urdf_loader.h"
#include "test/support/random_chain.h"
#include "test/support/run_command.h"

using namespace suture;
using test_support::Invocation;
using test_support::run_suture;

namespace {

const std::string kPsm = SUTURE_SOURCE_DIR "/config/urdf/psm_lnd.urdf";

}  // namespace

TEST(Cli, ModelFkJsonEqualsTheLibrary) {
  const Invocation r = run_suture("model fk --urdf " + kPsm + " --frame tool_tip --q 0.1,-0.2,0.12,0.3,0.2,-0.1,0.4 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  RobotModel model;
  ModelWorkspace ws;
  LoadError error;
  ASSERT_TRUE(load_urdf(kPsm.c_str(), &model, &error));
  JointVector q(7);
  q << 0.1, -0.2, 0.12, 0.3, 0.2, -0.1, 0.4;
  forward_kinematics(model, ws, q);
  const Eigen::Matrix4d T = frame_pose(model, ws, find_frame(model, "tool_tip")).matrix();
  for (int r_ = 0; r_ < 4; ++r_) {
    for (int c = 0; c < 4; ++c) EXPECT_EQ(j["pose"][r_][c].get<double>(), T(r_, c));
  }
}

TEST(Cli, ModelRneaJsonEqualsTheLibrary) {
  const Invocation r = run_suture("model rnea --urdf " + kPsm + " --q 0.1,0.2,0.1,0,0,0,0 --qd 1,0,0,0,0,0,0 --qdd 0,1,0,0,0,0,0 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  RobotModel model;
  ModelWorkspace ws;
  LoadError error;
  ASSERT_TRUE(load_urdf(kPsm.c_str(), &model, &error));
  JointVector q = JointVector::Zero(7), qd = JointVector::Zero(7), qdd = JointVector::Zero(7), tau;
  q[0] = 0.1, q[1] = 0.2, q[2] = 0.1, qd[0] = 1, qdd[1] = 1;
  inverse_dynamics(model, ws, q, qd, qdd, tau);
  for (int i = 0; i < 7; ++i) EXPECT_EQ(j["tau"][0][i].get<double>(), tau[i]);
}

TEST(Cli, BadInputsGiveOneClearLineAndANonZeroExit) {
  Invocation r = run_suture("model info --urdf /nonexistent/arm.urdf");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("/nonexistent/arm.urdf: cannot open URDF"), std::string::npos) << r.output;

  const std::string broken = test_support::write_temp_file("broken.urdf", "<robot name=\"r\"><link name=\"a\">");
  r = run_suture("model info --urdf " + broken);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find(broken + ": malformed URDF"), std::string::npos) << r.output;

  r = run_suture("model fk --urdf " + kPsm + " --q 0.1,0.2");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--q has 2 values; the model has 7 joints"), std::string::npos) << r.output;

  r = run_suture("model fk --urdf " + kPsm + " --q 0,0,abc,0,0,0,0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--q: element 3"), std::string::npos) << r.output;

  r = run_suture("model fk --urdf " + kPsm + " --frame elbow");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("no frame named 'elbow'"), std::string::npos) << r.output;

  r = run_suture("model teleport --urdf " + kPsm);
  EXPECT_EQ(r.exit_code, 2);

  r = run_suture("flyaway");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("unknown command 'flyaway'"), std::string::npos) << r.output;
}

TEST(Cli, DemoRefusesABadConfigurationBeforeRunning) {
  const std::string bad = test_support::write_temp_file("bad.json", "{\"loop\": {\"rate_hz\": 20}}");
  const Invocation r = run_suture("demo --config " + bad);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find(bad + ": /loop/rate_hz: 20 is out of range"), std::string::npos) << r.output;
}

TEST(Cli, FsmTablePrintsEveryRow) {
  const Invocation r = run_suture("fsm --table");
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("| 0 | teleop_idle | gripper_R |"), std::string::npos);
  EXPECT_NE(r.output.find("| fault | reset | no active fault | teleop_idle | leave safe state |"), std::string::npos);
}
