// `suture demo`: a short simulated run from a configuration, to see the pieces work together.
#include <cstdio>
#include <cstring>
#include <string>

#include "app/commands.h"
#include "core/config/config.h"
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/robot/arm_set.h"

namespace suture::app {
namespace {

const char kUsage[] =
    "usage: suture demo [--config FILE]\n"
    "  Loads the configuration and the arms, then integrates each master for 1 s of simulated\n"
    "  time twice: with gravity compensation (it should stay put) and without (it falls).\n";

// Semi-implicit Euler at 1 kHz; returns how far the tip frame moved, m.
double simulate_fall(const RobotModel& model, ModelWorkspace& ws, int tip, bool compensate) {
  JointVector q = JointVector::Zero(model.dof), qd = JointVector::Zero(model.dof), tau, qdd, g;
  forward_kinematics(model, ws, q);
  const Vec3 start = frame_pose(model, ws, tip).p;
  const double dt = 1e-3;
  for (int k = 0; k < 1000; ++k) {
    gravity_torques(model, ws, q, g);
    tau = compensate ? g : JointVector::Zero(model.dof);
    for (int i = 0; i < model.dof; ++i) tau[i] -= model.damping[i] * qd[i] + 0.05 * qd[i];
    forward_dynamics(model, ws, q, qd, tau, qdd);
    qd += dt * qdd;
    q += dt * qd;
    for (int i = 0; i < model.dof; ++i) {
      if (q[i] < model.position_min[i]) q[i] = model.position_min[i], qd[i] = 0.0;
      if (q[i] > model.position_max[i]) q[i] = model.position_max[i], qd[i] = 0.0;
    }
  }
  forward_kinematics(model, ws, q);
  return (frame_pose(model, ws, tip).p - start).norm();
}

}  // namespace

int demo_command(int argc, char** argv) {
  const char* config_path = "config/default.json";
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
  std::printf("configuration %s: backend %s, loop %.0f Hz\n", config_path, hal_backend_name(config.hal.backend),
              config.loop.rate_hz);
  for (int a = 0; a < kArmCount; ++a) {
    if (!arms.present[a]) continue;
    const RobotModel& m = arms.model[a];
    double mass = 0.0;
    for (int i = 0; i < m.dof; ++i) mass += m.body[i].mass;
    std::printf("  %-4s %-12s %d joints, %.2f kg moving, tip frame %s\n", arm_name(a), m.name, m.dof, mass,
                m.frame[arms.tip_frame[a]].name);
  }
  for (int a = 0; a < kArmCount; ++a) {
    if (!arms.present[a] || !arm_is_master(a)) continue;
    const double held = simulate_fall(arms.model[a], arms.workspace[a], arms.tip_frame[a], true);
    const double fell = simulate_fall(arms.model[a], arms.workspace[a], arms.tip_frame[a], false);
    std::printf("  %s over 1 s: handle moved %.3f mm with gravity compensation, %.1f mm without\n", arm_name(a),
                held * 1e3, fell * 1e3);
  }
  return 0;
}

}  // namespace suture::app
