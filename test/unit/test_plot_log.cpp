// tools/plot_log.py, the host tool that draws the study's figures from its LCM log and the joint
// traces from any suture log: run on a short study and on a `suture run` log, each PNG checked
// for its signature; a missing log refused with its name. Skips (saying why) when python3 cannot
// import matplotlib and lcm (tools/install_deps.sh installs both).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "test/support/run_command.h"

using suture::test_support::Invocation;

namespace {

Invocation shell(const std::string& command) { return suture::test_support::run_command(command); }

bool is_png(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[8] = {};
  in.read(head, 8);
  return in.gcount() == 8 && std::string(head, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

std::string temp_dir() {
  char path[] = "/tmp/suture-plot-XXXXXX";
  const char* made = mkdtemp(path);
  return made ? made : "/tmp";
}

const std::string kTool = std::string("python3 ") + SUTURE_SOURCE_DIR + "/tools/plot_log.py";
const std::string kTypes = std::string(" --types ") + SUTURE_MSGS_PYTHON_DIR;

class PlotLog : public ::testing::Test {
 protected:
  void SetUp() override {
    const Invocation probe = shell("python3 -c 'import matplotlib, lcm'");
    if (probe.exit_code != 0) GTEST_SKIP() << "python3 cannot import matplotlib and lcm: " << probe.output;
  }
};

}  // namespace

TEST_F(PlotLog, DrawsTheStudyFiguresFromTheStudyLog) {
  const std::string dir = temp_dir();
  const Invocation study = shell(std::string(SUTURE_BINARY) + " study --config " + SUTURE_SOURCE_DIR +
                                 "/config/study.json --quiet --subjects 1 --paradigms supervised,telemanipulation --out " +
                                 dir);
  ASSERT_EQ(study.exit_code, 0) << study.output;
  const Invocation plot = shell(kTool + " " + dir + "/study.lcmlog --out " + dir + kTypes);
  ASSERT_EQ(plot.exit_code, 0) << plot.output;
  for (const char* name : {"fnt_along_sigma.png", "tip_path.png", "time_force_bars.png", "joints.png"}) {
    EXPECT_TRUE(is_png(dir + "/" + name)) << name << "\n" << plot.output;
    EXPECT_NE(plot.output.find(name), std::string::npos) << plot.output;
  }
}

TEST_F(PlotLog, DrawsTheJointsOfAnyOtherLog) {
  const std::string dir = temp_dir();
  const Invocation run = shell(std::string(SUTURE_BINARY) + " run --config " + SUTURE_SOURCE_DIR +
                               "/config/default.json --lcm-url memq:// --duration 0.3 --log " + dir + "/run.lcmlog");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const Invocation plot = shell(kTool + " " + dir + "/run.lcmlog --out " + dir + kTypes);
  ASSERT_EQ(plot.exit_code, 0) << plot.output;
  EXPECT_TRUE(is_png(dir + "/joints.png")) << plot.output;
  EXPECT_EQ(plot.output.find("tip_path.png"), std::string::npos) << "no assisted phase in this log: " << plot.output;
}

TEST_F(PlotLog, RefusesAMissingLogByName) {
  const Invocation plot = shell(kTool + " /nonexistent/run.lcmlog" + kTypes);
  EXPECT_NE(plot.exit_code, 0);
  EXPECT_NE(plot.output.find("/nonexistent/run.lcmlog: no such log file"), std::string::npos) << plot.output;
}
