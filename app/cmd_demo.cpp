// `suture demo`: one stitch on the simulated HAL through the whole controller, to see the pieces
// work together: passwords typed with the master grippers, the stitch taken at the phantom's two
// marks, and a supervised needle insertion, with the metrics of Sec. V at the end.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "app/backends.h"
#include "app/commands.h"
#include "app/config_file.h"
#include "app/install_paths.h"
#include "app/realtime.h"
#include "core/assist/assist_config.h"
#include "core/assist/assist_setup.h"
#include "core/assist/assist_controller.h"
#include "app/run_config.h"
#include "core/loop/control_loop.h"
#include "core/robot/arm_set.h"
#include "hal/monotonic_clock.h"
#include "sim_hal/sim_backend.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture demo [--config FILE]\n"
    "  One stitch on the simulated HAL: a scripted operator types the stitch-selection password\n"
    "  (right then left gripper squeeze), presses coag, and the stitch is taken at the phantom's two\n"
    "  marks; then the insertion password, coag, and the supervised paradigm drives PSM1's needle\n"
    "  along the planned circle. Prints the progress, the metrics and the loop statistics.\n"
    "  The configuration must select the sim backend with /sim/world true.\n";

struct Demo {
  ControlLoop* loop;
  sim::SimBackend* sim;
  AssistController* assist;

  void run_ms(int ms) { loop->run(static_cast<uint64_t>(ms)); }
  void squeeze(sim::Hand hand) {
    sim->scripted_operator().set_gripper(hand, 0.0);
    run_ms(150);
    sim->scripted_operator().set_gripper(hand, 0.8);
    run_ms(150);
  }
  void type(const char* password) {
    for (const char* c = password; *c; ++c) squeeze(*c == 'R' ? sim::Hand::kRight : sim::Hand::kLeft);
    std::printf("  typed %-3s -> %s\n", password, fsm_state_name(assist->fsm.state));
  }
  void coag(bool down) {
    if (down) sim->scripted_operator().press(sim::Pedal::kCoag);
    else sim->scripted_operator().release(sim::Pedal::kCoag);
    run_ms(5);
    std::printf("  coag %-4s -> %s\n", down ? "down" : "up", fsm_state_name(assist->fsm.state));
  }
};

}  // namespace

int demo_command(int argc, char** argv) {
  const std::string default_config = default_config_file("default.json");
  const char* config_path = default_config.c_str();
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--config") && i + 1 < argc) {
      config_path = argv[++i];
    } else if (!std::strcmp(argv[i], "--help")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else {
      std::fprintf(stderr, "suture demo: unknown argument '%s'\n%s", argv[i], kUsage);
      return 2;
    }
  }
  static RunConfig config;
  ConfigErrors errors;
  if (!load_config(config_path, &config, &errors)) {
    errors.print(stderr);
    return 1;
  }
  if (config.hal.backend != HalBackend::kSim || !config.sim.world) {
    std::fprintf(stderr, "suture demo: %s: the demo needs /hal/backend \"sim\" and /sim/world true\n", config_path);
    return 2;
  }
  static ArmSet arms;
  static AssistController assist;
  static AssistSettings settings;
  std::string error;
  if (!load_arm_set(config, &arms, &error) || !assist_settings_from(config, &settings, &error)) {
    std::fprintf(stderr, "suture demo: %s\n", error.c_str());
    return 1;
  }
  settings.insertion_paradigm = ParadigmKind::kSupervised;  // the one paradigm that needs no operator skill
  OpenedBackend backend;
  if (!open_backend(config, &backend, &error)) {
    std::fprintf(stderr, "suture demo: %s\n", error.c_str());
    return 1;
  }
  auto* sim = static_cast<sim::SimBackend*>(backend.typed);
  const double dt = 1.0 / config.loop.rate_hz;
  if (!assist_init(assist, &arms, settings, dt, &error)) {
    std::fprintf(stderr, "suture demo: %s\n", error.c_str());
    close_backend(backend);
    return 1;
  }
  const sim::World& world = *sim->world();
  StitchSelection marks;
  marks.insertion_point = world.tissue().insertion_mark_world;
  marks.extraction_point = world.tissue().extraction_mark_world;
  marks.insertion_finger = marks.extraction_finger = Vec3(0.0, 0.0, -1.0);
  StitchPlan plan;
  JointVector q;
  if (!insertion_plan_for(settings, marks, &plan)) {
    error = "the phantom's marks make no stitch";
  } else if (insertion_start_joints(assist, arms, plan, &q, &error)) {
    sim->set_arm_state(static_cast<int>(ArmId::kPSM1), q, JointVector::Zero(q.size()));
  }
  if (!error.empty()) {
    std::fprintf(stderr, "suture demo: %s\n", error.c_str());
    close_backend(backend);
    return 1;
  }

  static ControlLoop loop;
  const LoopSettings loop_settings = loop_settings_from(config);
  LoopCallbacks callbacks;
  callbacks.context = &assist;
  callbacks.controller = assist_tick;
  callbacks.hal_faults = assist_hal_faults;
  enter_realtime(config.loop.realtime, stderr);
  if (!loop.start(backend.handle, loop_settings, callbacks)) {
    std::fprintf(stderr, "suture demo: the loop refused rate %.1f Hz\n", loop_settings.rate_hz);
    close_backend(backend);
    return 1;
  }
  std::printf("suture demo: %s, sim backend with the phantom, %.0f Hz loop\n", config_path, loop_settings.rate_hz);
  const double wall_start = monotonic_now_s();
  Demo demo{&loop, sim, &assist};
  sim->scripted_operator().set_gripper(sim::Hand::kRight, 0.8);
  sim->scripted_operator().set_gripper(sim::Hand::kLeft, 0.8);
  demo.run_ms(300);
  demo.type(settings.passwords.selection);
  demo.coag(true);
  const StitchRejection taken = assist_select_stitch(assist, marks);
  std::printf("  stitch at the marks (%.1f mm apart): %s, base angle %.1f deg\n",
              (marks.insertion_point - marks.extraction_point).norm() * 1e3, stitch_rejection_text(taken),
              assist.stitch.base_angle * 180.0 / M_PI);
  demo.coag(false);
  demo.type(settings.passwords.insertion);
  demo.coag(true);
  const PairCommand& command = assist.command[0];
  for (int ms = 0; ms < 10000 && !command.finished && assist.fsm.state == FsmState::kInsertionActive; ms += 500) {
    demo.run_ms(500);
    std::printf("  t %5.1f s  sigma %.3f  tip off the circle %.3f mm  f_nt %.2f N  needle %s\n",
                sim->now_ns() * 1e-9, command.sigma, assist.status.path_error * 1e3, assist.status.out_of_tangent_force,
                world.needle().exited ? "through" : (world.needle().entered ? "in the tissue" : "outside"));
  }
  const bool finished = command.finished;
  demo.coag(false);
  const double wall = monotonic_now_s() - wall_start;
  const PhaseMetrics& m = assist.status.metrics[0];
  std::printf("insertion (supervised): %.2f s, f_nt mean %.2f N max %.2f N, path error rms %.3f mm max %.3f mm\n",
              m.time_s, m.fnt_mean_N, m.fnt_max_N, m.path_rms_m * 1e3, m.path_max_m * 1e3);
  const sim::NeedleState& needle = world.needle();
  std::printf("needle: entered %.2f mm from the insertion mark, exited %.2f mm from the extraction mark\n",
              (needle.entry_point_world - marks.insertion_point).norm() * 1e3,
              (needle.exit_point_world - marks.extraction_point).norm() * 1e3);
  const LoopStatistics& s = loop.statistics();
  std::printf("loop: %llu ticks, %llu overruns, worst tick %.1f us, %.1f s simulated in %.2f s (%.0fx real time)\n",
              static_cast<unsigned long long>(s.ticks), static_cast<unsigned long long>(s.overruns),
              s.worst_tick_ns * 1e-3, sim->now_ns() * 1e-9, wall, sim->now_ns() * 1e-9 / wall);
  const bool ok = finished && needle.exited && loop.faults() == 0;
  close_backend(backend);
  if (!ok) std::fprintf(stderr, "suture demo: the stitch did not complete\n");
  return ok ? 0 : 1;
}

}  // namespace suture::app
