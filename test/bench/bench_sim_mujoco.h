// Part of test/bench/bench_sim.cpp: MuJoCo as the peer of the simulated arms, in the same run.
// Not a header of its own: bench_sim.cpp includes it once, so the benchmark stays one object and
// one binary and the flags test/bench/mujoco.mk gives that object reach it.
//
// What is compared: the four arms of a configuration, each stepped once per control period by
// the project's ArmSim and by MuJoCo (C API, one mjModel/mjData per arm, loaded by MuJoCo's own
// URDF importer from the same config/urdf/*.urdf), with the same time step, the same integrator
// and the same joint friction, contacts off. Both sides get the same joint efforts every period
// (EFFORT mode: the gravity torques at the start pose plus a slow sine), from the same start
// state at every batch.
//
// Why these are the same equations:
// - Integrator. The project (sim_hal/arm_sim.h) solves (M + diag(armature) + dt D) qdd = rhs
//   with D the local damping gains, then qd += dt qdd; q += dt qd (semi-implicit Euler).
//   MuJoCo's Euler integrator (mjINT_EULER) solves (M + diag(dof_armature) + h diag(dof_damping))
//   qacc = qfrc_smooth + qfrc_constraint and advances qvel += h qacc; qpos += h qvel: the same
//   scheme, with dof_damping in the part taken implicitly.
// - Friction. The project's law is tau_f = b qd + F tanh(qd / w) (core/model/joint_friction.h),
//   taken implicitly through its slope b + F (1 - tanh^2) / w. MuJoCo's own frictionloss is not
//   that law (a dry-friction constraint solved by its constraint solver, with soft-constraint
//   regularisation), so it is switched off (dof_frictionloss = 0). Instead, before every step each
//   dof gets dof_damping = b + F (1 - tanh^2) / w (its implicit slope, as on the project's side)
//   and MuJoCo's passive-force callback (mjcb_passive) replaces the -dof_damping qd MuJoCo
//   applies by -(b qd + F tanh(qd / w)). Same b, F, w per joint: the ArmSim's true_friction().
// - The rest: armature from the ArmSim's params (dof_armature); gravity = the arm's gravity_base
//   (each mjModel is in its arm's base frame); contacts off (mjDSBL_CONTACT; the URDFs have no
//   collision shapes either); the joint limits are inactive at the compared and the timed states
//   on both sides; the MTM gripper, prescribed (not dynamic) in the study's ArmSim, is a dynamic
//   joint on both sides here (prescribed_axis = -1), as MuJoCo has no such axis.
//
// Same numbers first: on 64 random states per arm, M(q), the free forward dynamics qdd and the
// qdd of one whole step (friction, armature, implicit slope) agree to kMujocoTolerance between the
// two sides before anything is timed; otherwise the figures are not timed and the bench exits 1.
// After the timing, the joint positions the two sides reach at the end of a batch (200 periods
// from the same start under the same efforts) must agree to kMujocoTolerance too.
#pragma once

#ifdef SUTURE_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#include "app/run_config.h"
#endif

namespace {

using namespace suture;

constexpr double kMujocoTolerance = 1e-6;  // relative: max |a - b| / max |b| on each state
constexpr int kMujocoStates = 64;
constexpr int kPeerPeriodsPerBatch = 200;  // periods per batch, as bench_sim's own
constexpr int kPeerChunks = 10;            // alternating timed chunks per batch and side

// One arm on the project's side as the peer comparison runs it.
struct ProjectPeerArm {
  sim::ArmSim arm;
  JointVector q0, effort0;
  std::string urdf;  // as the backend loaded it
};

// The arms of one configuration on the project's side, built from the backend's own ArmSims (the
// same model, base pose, friction and armature), the prescribed axis made dynamic.
struct ProjectPeer {
  ProjectPeerArm arm[HAL_ARM_COUNT];
  bool present[HAL_ARM_COUNT] = {};
  double dt = 0.0;
};

bool build_project_peer(const RunConfig& config, ProjectPeer& peer) {
  static sim::SimBackendConfig sim_config;
  sim_config = sim::sim_backend_config_from(config);
  sim_config.with_world = false;
  sim_config.substeps = 1;
  hal_backend* backend = nullptr;
  hal_error error{};
  if (sim_hal_methods.open(&sim_config, &backend, &error) != 0) {
    std::fprintf(stderr, "bench_sim: %s\n", error.message);
    return false;
  }
  sim::SimBackend* sim = sim::sim_backend(backend);
  peer.dt = static_cast<double>(sim->period_ns()) * 1e-9;
  const Vec3 gravity(sim_config.gravity_mps2[0], sim_config.gravity_mps2[1], sim_config.gravity_mps2[2]);
  static ModelWorkspace ws;
  bool ok = true;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    peer.present[a] = sim->present(a);
    if (!peer.present[a]) continue;
    const sim::ArmSim& source = sim->arm(a);
    sim::ArmSimParams params = source.params();
    params.prescribed_axis = -1;
    std::string why;
    ProjectPeerArm& p = peer.arm[a];
    if (!p.arm.init(source.model(), source.base_in_world(), gravity, source.tip_frame(), params, &why)) {
      std::fprintf(stderr, "bench_sim: peer arm %d: %s\n", a, why.c_str());
      ok = false;
      continue;
    }
    p.q0 = source.position();
    p.urdf = sim_config.arms[a].urdf;
    gravity_torques(p.arm.model(), ws, p.q0, p.effort0);
  }
  sim_hal_methods.close(backend);
  return ok;
}

// The efforts of period k (both sides): g(q0) plus a slow sine whose amplitude is the joint's
// friction at a moderate speed (0.2 rad/s, 0.02 m/s), so that every joint moves and none reaches
// its limits (where the two sides' limit laws differ: a spring here, a constraint in MuJoCo).
[[maybe_unused]] double peer_effort(const ProjectPeerArm& p, int joint, long k, double dt) {
  const JointFriction& f = p.arm.true_friction().joint[joint];
  const double speed = p.arm.model().type[joint] == JointType::kPrismatic ? 0.02 : 0.2;
  const double amplitude = friction_torque(f, speed);
  return p.effort0[joint] + amplitude * std::sin(2.0 * M_PI * 0.5 * k * dt + joint);
}

[[maybe_unused]] double clamp_effort(double value, double limit) {
  if (!(limit > 0.0)) return value;  // as ArmSim: an effort limit of 0 is "none given"
  return value > limit ? limit : (value < -limit ? -limit : value);
}

// The project's side back at the start state (untimed).
[[maybe_unused]] void project_peer_reset(ProjectPeer& peer) {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!peer.present[a]) continue;
    ProjectPeerArm& p = peer.arm[a];
    p.arm.set_state(p.q0, JointVector::Zero(p.q0.size()));
  }
}

// Runs periods [begin, end) of a batch on the project's side; returns ns per period.
[[maybe_unused]] double project_peer_chunk(ProjectPeer& peer, long begin, long end, double (*clock_ns)()) {
  hal_arm_output cmd{};
  cmd.amplifier_enable = 1;
  cmd.mode = HAL_MODE_EFFORT;
  const double t0 = clock_ns();
  for (long k = begin; k < end; ++k) {
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      if (!peer.present[a]) continue;
      ProjectPeerArm& p = peer.arm[a];
      for (int i = 0; i < p.arm.dof(); ++i) cmd.effort[i] = peer_effort(p, i, k, peer.dt);
      p.arm.command(cmd);
      p.arm.step(peer.dt);
    }
  }
  return (clock_ns() - t0) / static_cast<double>(end - begin);
}

#ifdef SUTURE_HAVE_MUJOCO

// One arm in MuJoCo.
struct MujocoArm {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  int dof_of_joint[kMaxJoints] = {};   // project joint -> MuJoCo dof (and qpos) index
  JointFriction friction[kMaxJoints];  // by MuJoCo dof
  double viscous[kMaxJoints] = {};
  double coulomb_force[kMaxJoints] = {};  // F tanh(qd / w) at the step's qd
  double coulomb_slope[kMaxJoints] = {};  // F (1 - tanh^2) / w at the step's qd
  bool with_friction = true;
};

struct MujocoPeer {
  MujocoArm arm[HAL_ARM_COUNT];
  ~MujocoPeer() {
    for (MujocoArm& a : arm) {
      if (a.d) mj_deleteData(a.d);
      if (a.m) mj_deleteModel(a.m);
    }
  }
};

MujocoArm* g_stepping = nullptr;  // the arm whose step is running, for the passive callback

// MuJoCo's passive force is -dof_damping qd (dof_damping = b + the Coulomb slope, taken
// implicitly by the Euler integrator); this makes it the project's -(b qd + F tanh(qd / w)).
void mujoco_project_friction(const mjModel* m, mjData* d) {
  const MujocoArm* arm = g_stepping;
  if (!arm || !arm->with_friction || arm->m != m) return;
  for (int i = 0; i < m->nv; ++i) d->qfrc_passive[i] += arm->coulomb_slope[i] * d->qvel[i] - arm->coulomb_force[i];
}

// Before each step: the implicit slope at this qd into dof_damping, the force for the callback.
void mujoco_prepare_friction(MujocoArm& arm) {
  if (!arm.with_friction) return;
  for (int i = 0; i < arm.m->nv; ++i) {
    const JointFriction& f = arm.friction[i];
    const double th = std::tanh(arm.d->qvel[i] / f.velocity_width);
    arm.coulomb_force[i] = f.coulomb * th;
    arm.coulomb_slope[i] = f.coulomb * (1.0 - th * th) / f.velocity_width;
    arm.m->dof_damping[i] = f.viscous + arm.coulomb_slope[i];
  }
}

void mujoco_step(MujocoArm& arm) {
  mujoco_prepare_friction(arm);
  g_stepping = &arm;
  mj_step(arm.m, arm.d);
  g_stepping = nullptr;
}

void mujoco_quiet(const char* message) { std::fprintf(stderr, "bench_sim: MuJoCo: %s\n", message); }

// Loads the arm's URDF with MuJoCo's importer and configures it as the header comment says.
bool load_mujoco_arm(const ProjectPeerArm& p, const char* urdf, double dt, MujocoArm& out) {
  char error[1024] = "";
  out.m = mj_loadXML(urdf, nullptr, error, sizeof error);
  if (!out.m) {
    std::fprintf(stderr, "bench_sim: MuJoCo cannot load %s: %s\n", urdf, error);
    return false;
  }
  const RobotModel& model = p.arm.model();
  if (out.m->nv != model.dof || out.m->nq != model.dof) {
    std::fprintf(stderr, "bench_sim: MuJoCo's %s has nq %d, nv %d; the project's %d joints\n", urdf, out.m->nq,
                 out.m->nv, model.dof);
    return false;
  }
  mjModel* m = out.m;
  m->opt.timestep = dt;
  m->opt.integrator = mjINT_EULER;
  m->opt.disableflags |= mjDSBL_CONTACT;
  for (int k = 0; k < 3; ++k) m->opt.gravity[k] = model.gravity_base[k];
  const ArmFriction& friction = p.arm.true_friction();
  for (int i = 0; i < model.dof; ++i) {
    const int joint = mj_name2id(m, mjOBJ_JOINT, model.joint_name[i]);
    if (joint < 0 || m->jnt_qposadr[joint] != m->jnt_dofadr[joint]) {
      std::fprintf(stderr, "bench_sim: MuJoCo's %s has no 1-dof joint '%s'\n", urdf, model.joint_name[i]);
      return false;
    }
    const bool prismatic = model.type[i] == JointType::kPrismatic;
    if (m->jnt_type[joint] != (prismatic ? mjJNT_SLIDE : mjJNT_HINGE)) {
      std::fprintf(stderr, "bench_sim: MuJoCo's joint '%s' is of another type\n", model.joint_name[i]);
      return false;
    }
    const int dof = m->jnt_dofadr[joint];
    out.dof_of_joint[i] = dof;
    out.friction[dof] = friction.joint[i];
    m->dof_frictionloss[dof] = 0.0;
    m->dof_damping[dof] = friction.joint[i].viscous;
    m->dof_armature[dof] = p.arm.params().armature[i];
  }
  out.d = mj_makeData(m);
  return out.d != nullptr;
}

void mujoco_set_state(MujocoArm& arm, const JointVector& q, const JointVector& qd) {
  mj_resetData(arm.m, arm.d);
  for (int i = 0; i < q.size(); ++i) {
    arm.d->qpos[arm.dof_of_joint[i]] = q[i];
    arm.d->qvel[arm.dof_of_joint[i]] = qd[i];
  }
}

// MuJoCo's side back at the start state (untimed).
void mujoco_peer_reset(ProjectPeer& peer, MujocoPeer& mj) {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!peer.present[a]) continue;
    mujoco_set_state(mj.arm[a], peer.arm[a].q0, JointVector::Zero(peer.arm[a].q0.size()));
  }
}

// Runs periods [begin, end) of a batch on MuJoCo's side; returns ns per period.
double mujoco_peer_chunk(ProjectPeer& peer, MujocoPeer& mj, long begin, long end, double (*clock_ns)()) {
  const double t0 = clock_ns();
  for (long k = begin; k < end; ++k) {
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      if (!peer.present[a]) continue;
      const ProjectPeerArm& p = peer.arm[a];
      MujocoArm& arm = mj.arm[a];
      for (int i = 0; i < p.arm.dof(); ++i) {
        arm.d->qfrc_applied[arm.dof_of_joint[i]] = clamp_effort(peer_effort(p, i, k, peer.dt), p.arm.model().effort_max[i]);
      }
      mujoco_step(arm);
    }
  }
  return (clock_ns() - t0) / static_cast<double>(end - begin);
}

double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const double scale = b.cwiseAbs().maxCoeff();
  const double diff = (a - b).cwiseAbs().maxCoeff();
  return scale > 0.0 ? diff / scale : diff;
}

// The worst relative errors over the random states of one arm.
struct Agreement {
  double mass = 0.0, free_qdd = 0.0, step_qdd = 0.0, step_q = 0.0;
  bool passed() const {
    return mass <= kMujocoTolerance && free_qdd <= kMujocoTolerance && step_qdd <= kMujocoTolerance &&
           step_q <= kMujocoTolerance;
  }
};

// M(q), the free forward dynamics and one whole step on kMujocoStates random states.
Agreement check_mujoco_arm(ProjectPeerArm& p, MujocoArm& arm, double dt, uint64_t seed) {
  Agreement worst;
  const RobotModel& model = p.arm.model();
  const int n = model.dof;
  mjModel* m = arm.m;
  mjData* d = arm.d;
  static ModelWorkspace ws;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<mjtNum> full(static_cast<size_t>(n) * n);
  std::vector<double> armature(n), damping(n);
  for (int i = 0; i < n; ++i) {
    armature[i] = m->dof_armature[arm.dof_of_joint[i]];
    damping[i] = m->dof_damping[arm.dof_of_joint[i]];
  }
  for (int k = 0; k < kMujocoStates; ++k) {
    JointVector q(n), qd(n), qdd_target(n), tau(n);
    for (int i = 0; i < n; ++i) {
      // Strictly inside the limits, so that neither side's limit force acts after the step.
      const double lo = model.position_min[i], hi = model.position_max[i];
      q[i] = lo + (hi - lo) * (0.05 + 0.45 * (unit(rng) + 1.0));
      qd[i] = (model.type[i] == JointType::kPrismatic ? 0.05 : 0.5) * unit(rng);
      qdd_target[i] = 2.0 * unit(rng);
    }
    inverse_dynamics(model, ws, q, qd, qdd_target, tau);  // moderate accelerations
    for (int i = 0; i < n; ++i) tau[i] = clamp_effort(tau[i], model.effort_max[i]);

    // M and the free forward dynamics: no armature, no passive force.
    JointMatrix M;
    mass_matrix(model, ws, q, M);
    JointVector qdd;
    forward_dynamics(model, ws, q, qd, tau, qdd);
    for (int i = 0; i < n; ++i) m->dof_armature[arm.dof_of_joint[i]] = 0.0;
    m->opt.disableflags |= mjDSBL_PASSIVE;
    mujoco_set_state(arm, q, qd);
    for (int i = 0; i < n; ++i) d->qfrc_applied[arm.dof_of_joint[i]] = tau[i];
    mj_forward(m, d);
    mj_fullM(m, full.data(), d->qM);
    Eigen::MatrixXd M_mj(n, n), qdd_mj(n, 1);
    for (int i = 0; i < n; ++i) {
      qdd_mj(i, 0) = d->qacc[arm.dof_of_joint[i]];
      for (int j = 0; j < n; ++j) M_mj(i, j) = full[arm.dof_of_joint[i] * n + arm.dof_of_joint[j]];
    }
    worst.mass = std::max(worst.mass, relative_error(Eigen::MatrixXd(M), M_mj));
    worst.free_qdd = std::max(worst.free_qdd, relative_error(Eigen::MatrixXd(qdd), qdd_mj));
    m->opt.disableflags &= ~mjDSBL_PASSIVE;
    for (int i = 0; i < n; ++i) {
      m->dof_armature[arm.dof_of_joint[i]] = armature[i];
      m->dof_damping[arm.dof_of_joint[i]] = damping[i];
    }

    // One whole step: friction, armature, the implicit slope, the integrator.
    p.arm.set_state(q, qd);
    hal_arm_output cmd{};
    cmd.amplifier_enable = 1;
    cmd.mode = HAL_MODE_EFFORT;
    for (int i = 0; i < n; ++i) cmd.effort[i] = tau[i];
    p.arm.command(cmd);
    p.arm.step(dt);
    mujoco_set_state(arm, q, qd);
    for (int i = 0; i < n; ++i) d->qfrc_applied[arm.dof_of_joint[i]] = tau[i];
    mujoco_step(arm);
    Eigen::MatrixXd step_qdd(n, 1), step_qdd_mj(n, 1), q1(n, 1), q1_mj(n, 1);
    for (int i = 0; i < n; ++i) {
      step_qdd(i, 0) = (p.arm.velocity()[i] - qd[i]) / dt;
      step_qdd_mj(i, 0) = (d->qvel[arm.dof_of_joint[i]] - qd[i]) / dt;
      q1(i, 0) = p.arm.position()[i];
      q1_mj(i, 0) = d->qpos[arm.dof_of_joint[i]];
    }
    worst.step_qdd = std::max(worst.step_qdd, relative_error(step_qdd, step_qdd_mj));
    worst.step_q = std::max(worst.step_q, relative_error(q1, q1_mj));
  }
  return worst;
}

#endif  // SUTURE_HAVE_MUJOCO

// The peer comparison for one configuration ("1ms": config/default.json, "5ms": the study's):
// builds both sides, checks them, then times batches of kPeerPeriodsPerBatch periods in chunks
// that alternate between the sides; appends the figures (medians over the chunks). False on a mismatch
// or an allocation on the project's side.
bool run_mujoco_peer(const RunConfig& config, const std::string& label, int batches, double (*clock_ns)(),
                     std::vector<bench::Figure>& figures) {
  static ProjectPeer peers[2];
  static int used = 0;
  ProjectPeer& peer = peers[used++ % 2];
  if (!build_project_peer(config, peer)) return false;
#ifndef SUTURE_HAVE_MUJOCO
  (void)batches;
  (void)clock_ns;
  (void)figures;
  std::printf("mujoco peer %s: MuJoCo NOT AVAILABLE (Debian libmujoco-dev was not found when this was built;\n"
              "  run tools/install_bench_deps.sh and rebuild); not compared\n", label.c_str());
  return true;
#else
  mju_user_warning = mujoco_quiet;  // to stderr, not to MUJOCO_LOG.TXT in the working folder
  mjcb_passive = mujoco_project_friction;
  static MujocoPeer mujocos[2];
  MujocoPeer& mj = mujocos[(used - 1) % 2];
  bool ok = true;
  Agreement all;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!peer.present[a]) continue;
    if (!load_mujoco_arm(peer.arm[a], peer.arm[a].urdf.c_str(), peer.dt, mj.arm[a])) return false;
    const Agreement e = check_mujoco_arm(peer.arm[a], mj.arm[a], peer.dt, 1000 + a);
    std::printf("mujoco peer %s, %s (%s): max relative error over %d states: M %.1e, free qdd %.1e, "
                "step qdd %.1e, step q %.1e -> %s (tolerance %.0e)\n",
                label.c_str(), hal_arm_name(static_cast<hal_arm>(a)), peer.arm[a].urdf.c_str(), kMujocoStates,
                e.mass, e.free_qdd, e.step_qdd, e.step_q, e.passed() ? "PASS" : "FAIL", kMujocoTolerance);
    ok = ok && e.passed();
    all.mass = std::max(all.mass, e.mass);
    all.free_qdd = std::max(all.free_qdd, e.free_qdd);
    all.step_qdd = std::max(all.step_qdd, e.step_qdd);
    all.step_q = std::max(all.step_q, e.step_q);
  }
  const std::string key = "mujoco_" + label;
  figures.push_back({key + ".check_mass_rel_err", "relative", all.mass, "tolerance", kMujocoTolerance,
                     all.mass / kMujocoTolerance});
  figures.push_back({key + ".check_qdd_rel_err", "relative", std::max(all.free_qdd, all.step_qdd), "tolerance",
                     kMujocoTolerance, std::max(all.free_qdd, all.step_qdd) / kMujocoTolerance});
  if (!ok) {
    std::printf("mujoco peer %s: MISMATCH, nothing timed\n", label.c_str());
    return false;
  }

  // A batch: both sides from the start state, 200 periods each, timed in chunks of 20 periods
  // that alternate between the sides (the order swapped every chunk), so that load from
  // elsewhere on the machine lands on both alike; every chunk is one sample.
  std::vector<double> t_project, t_mujoco;
  t_project.reserve(static_cast<size_t>(batches) * kPeerChunks);
  t_mujoco.reserve(static_cast<size_t>(batches) * kPeerChunks);
  constexpr long kChunk = kPeerPeriodsPerBatch / kPeerChunks;
  project_peer_reset(peer);  // warm-up
  project_peer_chunk(peer, 0, kPeerPeriodsPerBatch, clock_ns);
  mujoco_peer_reset(peer, mj);
  mujoco_peer_chunk(peer, mj, 0, kPeerPeriodsPerBatch, clock_ns);
  uint64_t allocations = 0;
  for (int b = 0; b < batches; ++b) {
    project_peer_reset(peer);
    mujoco_peer_reset(peer, mj);
    for (int c = 0; c < kPeerChunks; ++c) {
      for (int side = 0; side < 2; ++side) {
        if ((side + b + c) % 2 == 0) {
          const test_support::AllocationScope scope;
          t_project.push_back(project_peer_chunk(peer, c * kChunk, (c + 1) * kChunk, clock_ns));
          allocations += scope.allocations();
        } else {
          t_mujoco.push_back(mujoco_peer_chunk(peer, mj, c * kChunk, (c + 1) * kChunk, clock_ns));
        }
      }
    }
  }
  // Same trajectories: after a batch both sides end at the same state.
  double trajectory = 0.0;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!peer.present[a]) continue;
    const ProjectPeerArm& p = peer.arm[a];
    for (int i = 0; i < p.arm.dof(); ++i) {
      trajectory = std::max(trajectory, std::fabs(p.arm.position()[i] - mj.arm[a].d->qpos[mj.arm[a].dof_of_joint[i]]));
    }
  }
  const double project_ns = bench::median(t_project), mujoco_ns = bench::median(t_mujoco);
  const double period_ns = peer.dt * 1e9;
  std::printf("mujoco peer %s: %d batches of %d periods of %.0f ms, in %d alternating chunks per side; after a "
              "batch the two sides' joint positions differ by at most %.1e (rad or m); %llu project allocations\n",
              label.c_str(), batches, kPeerPeriodsPerBatch, peer.dt * 1e3, kPeerChunks, trajectory,
              static_cast<unsigned long long>(allocations));
  figures.push_back({key + ".arms.period", "ns", project_ns, "mujoco", mujoco_ns, project_ns / mujoco_ns});
  figures.push_back({key + ".arms.speed", "x realtime", period_ns / project_ns, "mujoco", period_ns / mujoco_ns,
                     mujoco_ns / project_ns});
  figures.push_back({key + ".trajectory_max_diff", "rad or m", trajectory, "", NAN, NAN});
  if (!(trajectory <= kMujocoTolerance)) {
    std::printf("mujoco peer %s: MISMATCH, the timed trajectories end %.1e apart\n", label.c_str(), trajectory);
    return false;
  }
  return allocations == 0 || !test_support::allocation_counting_active();
#endif
}

}  // namespace
