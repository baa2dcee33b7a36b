// The emulator as a process (`suture fpga-emulator`) and the controller in this one, meeting only
// in the register window: the assist controller runs unchanged on the "fpga" backend opened from
// the configuration by app/'s backend table, in lockstep (board clock) and in real time (host
// clock); when the emulator process ends, the window reads all ones and the backend fails its
// read, naming the absent board.
#include <gtest/gtest.h>

#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "app/backends.h"
#include "app/config_file.h"
#include "core/assist/assist_controller.h"
#include "app/run_config.h"
#include "core/loop/control_loop.h"
#include "core/robot/arm_set.h"

extern char** environ;

using namespace suture;

namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void replace_all(std::string& text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
}

// config/fpga.json with absolute URDF paths, its own window, the clock and the pacing given.
std::string write_config(const char* name, bool lockstep) {
  struct stat st;
  const std::string dir = stat("/dev/shm", &st) == 0 && S_ISDIR(st.st_mode) ? "/dev/shm" : "/tmp";
  const std::string tag = std::to_string(getpid()) + "-" + name;
  std::string text = read_text(SUTURE_SOURCE_DIR "/config/fpga.json");
  replace_all(text, "\"urdf/", "\"" SUTURE_SOURCE_DIR "/config/urdf/");
  replace_all(text, "/dev/shm/suture-fpga", dir + "/suture-test-fpga-" + tag);
  if (lockstep) {
    replace_all(text, "\"clock\": \"host\"", "\"clock\": \"board\"");
    replace_all(text, "\"lockstep\": false", "\"lockstep\": true");
  } else {
    // Two processes on a shared machine: a late board refresh is not what this test is about.
    replace_all(text, "\"watchdog_ms\": 30,", "\"watchdog_ms\": 30,\n      \"stale_reads\": 50,");
  }
  const std::string path = "/tmp/suture-test-fpga-" + tag + ".json";
  std::ofstream(path) << text;
  return path;
}

struct EmulatorProcess {
  pid_t pid = -1;
  FILE* out = nullptr;
  std::string ready_line;

  bool start(const std::string& config) {
    int pipe_fds[2];
    if (pipe(pipe_fds) != 0) return false;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], 1);
    posix_spawn_file_actions_addclose(&actions, pipe_fds[0]);
    const std::string binary = SUTURE_BINARY;
    char* argv[] = {const_cast<char*>(binary.c_str()), const_cast<char*>("fpga-emulator"),
                    const_cast<char*>("--config"), const_cast<char*>(config.c_str()), nullptr};
    const int spawned = posix_spawn(&pid, binary.c_str(), &actions, nullptr, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(pipe_fds[1]);
    if (spawned != 0) {
      close(pipe_fds[0]);
      pid = -1;
      return false;
    }
    out = fdopen(pipe_fds[0], "r");
    char line[512];
    if (!std::fgets(line, sizeof line, out)) return false;
    ready_line = line;
    return ready_line.find("ready") != std::string::npos;
  }
  int stop() {
    if (pid < 0) return -1;
    kill(pid, SIGTERM);
    int status = 0;
    waitpid(pid, &status, 0);
    pid = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  ~EmulatorProcess() {
    stop();
    if (out) fclose(out);
  }
};

bool tick(void* context, const hal_input_frame& in, hal_output_frame& out) {
  return assist_tick(static_cast<AssistController*>(context), in, out);
}

void run_against_the_process(const char* name, bool lockstep) {
  const std::string config_path = write_config(name, lockstep);
  static RunConfig config;
  ConfigErrors errors;
  ASSERT_TRUE(load_config(config_path.c_str(), &config, &errors)) << errors.messages.front();
  ASSERT_EQ(config.hal.backend, HalBackend::kFpga);
  ASSERT_EQ(config.hal.fpga.clock, lockstep ? FpgaClock::kBoard : FpgaClock::kHost);
  ASSERT_EQ(config.hal.fpga.stale_reads, lockstep ? 2 : 50);
  EmulatorProcess emulator;
  ASSERT_TRUE(emulator.start(config_path)) << "no ready line from " << SUTURE_BINARY << ": " << emulator.ready_line;
  EXPECT_NE(emulator.ready_line.find("8 boards"), std::string::npos) << emulator.ready_line;

  static ArmSet arms;
  static AssistController assist;
  std::string error;
  ASSERT_TRUE(load_arm_set(config, &arms, &error)) << error;
  AssistSettings settings;
  ASSERT_TRUE(assist_init(assist, &arms, settings, 1.0 / config.loop.rate_hz, &error)) << error;
  app::OpenedBackend backend;
  ASSERT_TRUE(app::open_backend(config, &backend, &error)) << error;
  ASSERT_STREQ(backend.handle.methods->name, "fpga");
  static ControlLoop loop;
  LoopSettings loop_settings;
  loop_settings.rate_hz = config.loop.rate_hz;
  loop_settings.max_consecutive_overruns = 1000;  // a shared machine; the pacing is not under test
  LoopCallbacks callbacks;
  callbacks.context = &assist;
  callbacks.controller = tick;
  callbacks.hal_faults = assist_hal_faults;
  ASSERT_TRUE(loop.start(backend.handle, loop_settings, callbacks));

  const int64_t start = loop.last_input().timestamp_ns;
  loop.run(300);
  EXPECT_EQ(loop.faults(), 0u);
  EXPECT_EQ(assist.fsm.state, FsmState::kTeleopIdle);
  hal_fault_report report;
  backend.handle.methods->faults(backend.handle.backend, &report);
  EXPECT_EQ(report.latched, 0u) << report.last_message;
  const hal_input_frame& in = loop.last_input();
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    EXPECT_TRUE(in.arm[a].present);
    for (int i = 0; i < in.arm[a].axis_count; ++i) EXPECT_EQ(in.arm[a].axis_status[i] & ~HAL_AXIS_STALE, 0u);
  }
  // The PSMs hold where they started (insertion at 0.10 m), through the host-side servo.
  EXPECT_NEAR(in.arm[HAL_ARM_PSM1].position[2], 0.10, 2e-3);
  if (lockstep) {
    EXPECT_EQ(in.timestamp_ns - start, 299 * 1000000) << "one control period per post";
  }

  // The emulator goes: its boards read all ones, the read fails and names one.
  EXPECT_EQ(emulator.stop(), 0);
  loop.run(2);
  EXPECT_TRUE(loop.faults() & static_cast<uint32_t>(LoopFault::kReadFailed));
  backend.handle.methods->faults(backend.handle.backend, &report);
  EXPECT_TRUE(report.active & HAL_FAULT_COMMUNICATION);
  EXPECT_NE(std::string(report.last_message).find("absent, its registers read all ones"), std::string::npos)
      << report.last_message;
  app::close_backend(backend);
  unlink(config_path.c_str());
}

}  // namespace

TEST(FpgaProcess, TheControllerRunsOnTheEmulatorProcessInLockstep) { run_against_the_process("lockstep", true); }

TEST(FpgaProcess, TheControllerRunsOnTheEmulatorProcessInRealTime) { run_against_the_process("realtime", false); }
