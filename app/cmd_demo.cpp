// `suture demo`: the loop on the configured HAL (the simulated one by default) for a few
// seconds: masters under gravity compensation, slaves holding, a scripted hand pushing the
// right master, then the loop statistics.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "app/backends.h"
#include "app/commands.h"
#include "app/realtime.h"
#include "core/config/config.h"
#include "core/control/gravity_hold.h"
#include "core/loop/control_loop.h"
#include "core/model/kinematics.h"
#include "core/robot/arm_set.h"
#include "sim_hal/sim_backend.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture demo [--config FILE] [--seconds S]\n"
    "  Runs the control loop for S simulated seconds (default 3) on the configured HAL. On the\n"
    "  simulated HAL a scripted hand pushes the right master with 2 N along +x between 0.5 s and\n"
    "  1.5 s; the masters are gravity-compensated, so the handle drifts with the push and stops.\n";

double wall_seconds() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

Vec3 handle_position(ArmSet& arms, const hal_input_frame& in, int arm) {
  JointVector q(arms.model[arm].dof);
  for (int i = 0; i < q.size(); ++i) q[i] = in.arm[arm].position[i];
  forward_kinematics(arms.model[arm], arms.workspace[arm], q);
  return arms.base_in_world[arm] * frame_pose(arms.model[arm], arms.workspace[arm], arms.tip_frame[arm]).p;
}

}  // namespace

int demo_command(int argc, char** argv) {
  const char* config_path = "config/default.json";
  double seconds = 3.0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--config") && i + 1 < argc) {
      config_path = argv[++i];
    } else if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) {
      char* end = nullptr;
      seconds = std::strtod(argv[++i], &end);
      if (*end || !(seconds > 0.0) || seconds > 3600.0) {
        std::fprintf(stderr, "suture demo: --seconds: '%s' is not a duration in (0, 3600]\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--help")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else {
      std::fprintf(stderr, "suture demo: unknown argument '%s'\n%s", argv[i], kUsage);
      return 2;
    }
  }
  static Config config;
  ConfigErrors errors;
  if (!load_config(config_path, &config, &errors)) {
    errors.print(stderr);
    return 1;
  }
  static ArmSet arms;
  std::string error;
  if (!load_arm_set(config, &arms, &error)) {
    std::fprintf(stderr, "suture demo: %s\n", error.c_str());
    return 1;
  }
  OpenedBackend backend;
  if (!open_backend(config, &backend, &error)) {
    std::fprintf(stderr, "suture demo: %s\n", error.c_str());
    return 1;
  }
  auto* sim = config.hal.backend == HalBackend::kSim ? static_cast<sim::SimBackend*>(backend.typed) : nullptr;
  if (sim) {
    sim->scripted_operator().apply_hand_wrench(sim::Hand::kRight, Vec3(2.0, 0.0, 0.0), Vec3::Zero(), 500000000);
    sim->scripted_operator().apply_hand_wrench(sim::Hand::kRight, Vec3::Zero(), Vec3::Zero(), 1500000000);
  }

  static GravityHoldController controller;
  controller.arms = &arms;
  LoopSettings settings;
  settings.rate_hz = config.loop.rate_hz;
  settings.max_consecutive_overruns = static_cast<uint32_t>(config.loop.max_consecutive_overruns);
  LoopCallbacks callbacks;
  callbacks.context = &controller;
  callbacks.controller = gravity_hold_tick;
  static ControlLoop loop;
  enter_realtime(config.loop.realtime, stderr);
  if (!loop.start(backend.handle, settings, callbacks)) {
    std::fprintf(stderr, "suture demo: the loop refused rate %.1f Hz\n", settings.rate_hz);
    close_backend(backend);
    return 1;
  }
  const uint64_t ticks = static_cast<uint64_t>(std::llround(seconds * settings.rate_hz));
  std::printf("suture demo: %s backend, %.0f Hz, %.1f s (%llu ticks)\n", hal_backend_name(config.hal.backend),
              settings.rate_hz, seconds, static_cast<unsigned long long>(ticks));
  loop.step();
  const Vec3 start = handle_position(arms, loop.last_input(), 0);
  const double wall_start = wall_seconds();
  for (int second = 0; second * settings.rate_hz < ticks; ++second) {
    const uint64_t chunk = std::min<uint64_t>(static_cast<uint64_t>(settings.rate_hz), ticks - second * settings.rate_hz);
    loop.run(chunk);
    const Vec3 p = handle_position(arms, loop.last_input(), 0);
    std::printf("  t = %4.1f s  MTMR handle moved %6.1f mm  faults 0x%x\n", (second * settings.rate_hz + chunk) / settings.rate_hz,
                (p - start).norm() * 1e3, loop.faults());
  }
  const double wall = wall_seconds() - wall_start;
  const LoopStatistics& s = loop.statistics();
  std::printf("loop: %llu ticks, %llu overruns, worst lateness %.3f ms, worst tick %.1f us, %.0fx real time\n",
              static_cast<unsigned long long>(s.ticks), static_cast<unsigned long long>(s.overruns),
              s.worst_lateness_ns * 1e-6, s.worst_tick_ns * 1e-3, seconds / wall);
  hal_fault_report report{};
  backend.handle.methods->faults(backend.handle.backend, &report);
  if (report.latched) std::printf("HAL faults latched: 0x%x (%s)\n", report.latched, report.last_message);
  close_backend(backend);
  return loop.faults() == 0 ? 0 : 1;
}

}  // namespace suture::app
