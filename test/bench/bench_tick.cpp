// The assistive controller's whole tick (assist_tick: estimation of the four arms, slave force,
// console events and password FSM, the active paradigm, stitch adaptation, master impedance of
// both MTMs, slave IK of both PSMs, safety checks, metrics), in each paradigm, without the
// simulation.
//
// 1. Record: for each paradigm, a simulated insertion (test/support/assist_rig.h, the scripted
//    operator doing what test_assist_paradigms_on_sim does) from the tick before the coag pedal
//    goes down; the loop's telemetry hook copies every input frame into a preallocated array,
//    and the controller is copied just before the first recorded tick.
// 2. Replay: the copy is restored into a separate controller and the frames are fed to
//    assist_tick; only assist_tick is timed (steady_clock around each call). Several passes.
//    Allocations are counted over the replay (must be 0).
// 3. Parts: one more pass times, per tick, the main blocks on scratch copies of their state
//    with this tick's inputs (the previous tick's command and reading for the reference-dependent
//    ones): estimation (FK, Jacobian, momentum observer with the masters' g and M, J^-T of the
//    four arms), master impedance (both MTMs, on the terms the estimation handed over), slave IK
//    (both PSMs) and the paradigm step (engaged pairs); "other" is the same tick's assist_tick
//    minus those (FSM, console events, force fusion, adaptation, plans, metrics). It can come out
//    negative (seen: -0.2 us): the parts run first, on scratch copies, and leave the tick itself
//    warm caches, so the parts' sum is an upper bound and "other" a residual, not a measurement.
//
// tick.1500hz.telemanipulation.*: the same replay of a teleoperation recorded with the controller
// and loop at the dVRK's 1.5 kHz (dt 1/1500 s), against the goals and the 667 us period.
// Figures (DIR/tick.json): tick.<paradigm>.median / .p99 and tick.all.median / .p99 in ns against
// the goal (10 us median, 25 us p99) (wall clock); tick.all.cpu_mean, the thread CPU time per tick
// (unaffected by preemption on a loaded machine) as a mean over the timed passes and as median and
// p99 of a separate pass timed per tick; tick.all.best_of_passes.*, each tick's fastest of the
// passes (filters preemption); parts as medians (no reference); allocations.
// collision.psms_apart / .psms_close: the collision monitor of the safety stage alone, per call
// (both PSMs), against its goal (3 us median, 6 us p99); collision.scaling: a call that scales
// (no goal); see time_collision. plausibility.check.median / .p99: the plausibility check alone
// per call, every paradigm's recorded frames (no goal; none refused); see time_plausibility.
// Exit 1 if anything allocates in the replay or a run could not be set up.
#include <time.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/assist/assist_config.h"
#include "core/assist/assist_controller.h"
#include "core/safety/collision_monitor.h"
#include "core/estimation/momentum_observer.h"
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/momentum.h"
#include "test/bench/bench_report.h"
#include "test/support/alloc_counter.h"
#include "test/support/assist_rig.h"

using namespace suture;
using test_support::AssistRig;

namespace {

constexpr int kFrames = 3000;   // 3 s of each paradigm
constexpr int kPasses = 5;      // timed replays of each recording
constexpr double kGoalMedianNs = 10000.0;
constexpr double kGoalP99Ns = 25000.0;

const ParadigmKind kKinds[] = {ParadigmKind::kTelemanipulation, ParadigmKind::kSupervised,
                               ParadigmKind::kSharedVirtualFixture, ParadigmKind::kSharedMapping};
constexpr int kKindCount = 4;

struct Recording {
  ParadigmKind kind = ParadigmKind::kTelemanipulation;
  std::unique_ptr<AssistRig> rig;              // keeps the arms the controller points to
  std::unique_ptr<AssistController> snapshot;  // the controller before the first recorded tick
  std::vector<hal_input_frame> frames;
  double live_sigma = 0.0;                     // status.sigma after the recorded run
  FsmState live_state = FsmState::kTeleopIdle;
};

// The scripted operator of test_assist_paradigms_on_sim for one paradigm's insertion, recorded.
bool record(ParadigmKind kind, Recording* rec, std::string* error) {
  rec->kind = kind;
  rec->rig = std::make_unique<AssistRig>();
  AssistRig& rig = *rec->rig;
  AssistSettings settings;
  settings.insertion_paradigm = kind;
  if (!rig.open(settings, error)) return false;
  if (!test_support::place_psm1_at_path_start(rig, test_support::marks_selection(rig.world()), error)) return false;
  if (!test_support::select_marks_stitch(rig, error)) return false;
  if (kind == ParadigmKind::kTelemanipulation) {
    rig.squeeze(sim::Hand::kRight);
    rig.op().set_gripper(sim::Hand::kRight, 0.0);  // the second R held: PSM1 keeps the needle
    rig.run_ms(150);
  } else {
    rig.type("RR");
  }
  if (rig.assist.fsm.state != FsmState::kInsertionArmed) {
    *error = "insertion not armed";
    return false;
  }
  const Pose handle0 = rig.sim->arm(0).tip_pose_world();
  sim::HandImpedance relaxed;
  relaxed.linear_stiffness = 0.0;
  relaxed.linear_damping = kind == ParadigmKind::kSharedVirtualFixture ? 20.0 : 2.0;
  if (kind == ParadigmKind::kSharedVirtualFixture || kind == ParadigmKind::kSharedMapping) {
    rig.op().hold_handle_at(sim::Hand::kRight, handle0, relaxed);
  } else {
    rig.op().hold_handle_at(sim::Hand::kRight, handle0);
  }
  rig.run_ms(1);

  rec->frames.resize(kFrames);
  rec->snapshot = std::make_unique<AssistController>(rig.assist);
  rig.record = rec->frames.data();
  rig.record_capacity = rec->frames.size();
  rig.recorded = 0;
  rig.op().press(sim::Pedal::kCoag);
  rig.run_ms(5);
  if (rig.assist.fsm.state != FsmState::kInsertionActive) {
    *error = std::string("insertion did not start: ") + fsm_state_name(rig.assist.fsm.state);
    return false;
  }
  const StitchPlan plan = rig.assist.plan[0];
  if (kind == ParadigmKind::kSharedMapping) {
    Pose rolled = handle0;
    rolled.R = handle0.R * Eigen::AngleAxisd(1.05 * plan.path.sweep(), Vec3::UnitZ()).toRotationMatrix();
    rig.op().move_hand_to(sim::Hand::kRight, rolled, 2.5);
  } else if (kind == ParadigmKind::kTelemanipulation) {
    const Vec3 tangent = (plan.frame.R * plan.path.tip_position_derivative(0.0)).normalized();
    const Vec3 normal = (plan.frame.R * plan.path.tip_twist(0.0, 1.0).tail<3>()).normalized();
    Pose pushed = handle0;
    pushed.p += tangent * 0.006 / settings.paradigms.telemanipulation.scale;
    rig.op().move_hand_to(sim::Hand::kRight, pushed, 1.0);
    Pose turned = pushed;
    turned.R = Eigen::AngleAxisd(plan.path.sweep(), normal).toRotationMatrix() * handle0.R;
    rig.op().move_hand_to(sim::Hand::kRight, turned, 1.8, rig.now() + 1100 * test_support::kMs);
  }
  while (rig.recorded < rig.record_capacity) {
    if (kind == ParadigmKind::kSharedVirtualFixture) {
      Vec3 direction = rig.assist.command[0].master_reference_twist.head<3>();
      if (direction.norm() < 1e-4) direction = plan.frame.R * plan.path.tip_position_derivative(rig.assist.status.sigma);
      rig.op().apply_hand_wrench(sim::Hand::kRight, direction.normalized(), Vec3::Zero());
    }
    rig.run_ms(1);
  }
  rig.record = nullptr;
  rec->live_sigma = rig.assist.status.sigma;
  rec->live_state = rig.assist.fsm.state;
  if (rig.loop.faults() != 0 || rig.assist.status.faults != 0) {
    *error = "the recorded run faulted";
    return false;
  }
  return true;
}

// Teleoperation at the dVRK's servo rate: the rig at 1.5 kHz (controller dt and loop 1/1500 s),
// the right hand holding MTMR, coag pressed and the handle moved 3 cm over 2 s, recorded for
// kFrames1500 ticks (3 s) from the coag press.
constexpr int kFrames1500 = 4500;
struct Loop1500 {
  AssistController* assist = nullptr;
  Recording* rec = nullptr;
  size_t recorded = 0;
};
bool loop1500_tick(void* c, const hal_input_frame& in, hal_output_frame& out) {
  return assist_tick(static_cast<Loop1500*>(c)->assist, in, out);
}
void loop1500_faults(void* c, const hal_fault_report& r) { assist_take_hal_faults(*static_cast<Loop1500*>(c)->assist, r); }
void loop1500_record(void* c, const hal_input_frame& in, const hal_output_frame&, const LoopStatistics&, uint32_t) {
  auto* l = static_cast<Loop1500*>(c);
  if (l->rec && l->recorded < l->rec->frames.size()) l->rec->frames[l->recorded++] = in;
}

// The rig's simulated robot driven by a loop of this file's own at 1.5 kHz (the simulation
// advances to each deadline, so its physics follows the period), the controller re-initialised
// with dt 1/1500 s.
bool record_teleop_1500(Recording* rec, std::string* error) {
  rec->kind = ParadigmKind::kTelemanipulation;
  rec->rig = std::make_unique<AssistRig>();
  AssistRig& rig = *rec->rig;
  if (!rig.open(AssistSettings{}, error)) return false;
  if (!assist_init(rig.assist, &rig.arms, AssistSettings{}, 1.0 / 1500.0, error)) return false;
  static Loop1500 context;
  context = Loop1500{&rig.assist, nullptr, 0};
  static ControlLoop loop;
  LoopSettings ls;
  ls.rate_hz = 1500.0;
  LoopCallbacks cb;
  cb.context = &context;
  cb.controller = loop1500_tick;
  cb.hal_faults = loop1500_faults;
  cb.telemetry = loop1500_record;
  if (!loop.start(hal_handle{&sim_hal_methods, rig.handle}, ls, cb)) {
    *error = "the 1.5 kHz loop does not start";
    return false;
  }
  const Pose handle0 = rig.sim->arm(0).tip_pose_world();
  rig.op().set_gripper(sim::Hand::kRight, 0.8);
  rig.op().set_gripper(sim::Hand::kLeft, 0.8);
  rig.op().hold_handle_at(sim::Hand::kRight, handle0);
  loop.run(225);  // 150 ms
  rec->frames.resize(kFrames1500);
  rec->snapshot = std::make_unique<AssistController>(rig.assist);
  context.rec = rec;
  rig.op().press(sim::Pedal::kCoag);
  Pose moved = handle0;
  moved.p += Vec3(0.02, -0.02, 0.01);
  rig.op().move_hand_to(sim::Hand::kRight, moved, 2.0, rig.now() + 150 * test_support::kMs);
  loop.run(kFrames1500);
  context.rec = nullptr;
  rec->live_state = rig.assist.fsm.state;
  if (context.recorded != rec->frames.size() || loop.faults() != 0 || rig.assist.status.faults != 0) {
    *error = "the recorded run faulted or fell short";
    return false;
  }
  if (rig.assist.fsm.state != FsmState::kTeleopActive) {
    *error = std::string("teleoperation not active at 1.5 kHz: ") + fsm_state_name(rig.assist.fsm.state);
    return false;
  }
  return true;
}

// ---- the parts, as estimate_arm / master_effort / slave_position / the paradigm step do them (a
// master's estimation includes the g and M its impedance controller then reuses) ----

volatile double g_sink = 0.0;  // keeps the scratch computations observable

// The estimation's own breakdown, summed over the four arms of one tick.
struct EstimationSplit {
  double kinematics = 0.0;  // forward kinematics, tip Jacobian to world
  double observer = 0.0;    // observer_update: p = M qd, C^T qd, g in one pass, the residual
  double wrench = 0.0;      // damped J^-T
};

void estimate_arm(AssistController& c, int a, const hal_arm_input& in, MomentumObserver& observer,
                  ImpedanceArmTerms& master_terms, Vec6* wrench, EstimationSplit* split) {
  const RobotModel& model = c.arms->model[a];
  ModelWorkspace& ws = c.arms->workspace[a];
  double t0 = bench::now_ns();
  const int n = model.dof;
  JointVector q(n), qd(n), tau(n);
  for (int i = 0; i < n; ++i) {
    q[i] = in.position[i];
    qd[i] = in.velocity[i];
  }
  forward_kinematics(model, ws, q);
  const int tip = c.arms->tip_frame[a];
  const bool master = a < kPairCount;
  const Pose tip_in_base = frame_pose(model, ws, tip);
  Jacobian local_jacobian;
  Jacobian& J = master ? master_terms.jacobian : local_jacobian;
  frame_jacobian(model, ws, tip, JacobianFrame::kWorld, J);
  Jacobian Jw(6, n);
  Vec6 twist = Vec6::Zero();
  const Mat3& Rb = c.arms->base_in_world[a].R;
  for (int j = 0; j < n; ++j) {
    for (int half = 0; half < 6; half += 3) {
      const double x = J(half, j), y = J(half + 1, j), z = J(half + 2, j);
      for (int row = 0; row < 3; ++row) {
        const double value = Rb(row, 0) * x + Rb(row, 1) * y + Rb(row, 2) * z;
        Jw(half + row, j) = value;
        twist[half + row] += value * qd[j];
      }
    }
  }
  g_sink = g_sink + twist[0] + tip_in_base.p[0];
  double t1 = bench::now_ns();
  split->kinematics += t1 - t0;
  for (int i = 0; i < n; ++i) tau[i] = in.effort[i];
  subtract_friction(c.arms->friction[a], qd, tau);
  JointVector momentum, coriolis_transpose_qd, local_gravity;
  JointVector& gravity = master ? master_terms.gravity : local_gravity;
  const bool with_mass = master && !(c.impedance[a].params.apparent_mass > 0.0);
  observer_terms_from_kinematics(model, ws, qd, momentum, coriolis_transpose_qd, gravity,
                                 with_mass ? &master_terms.mass : nullptr);
  observer_update_from_terms(observer, momentum, coriolis_transpose_qd, gravity, tau, c.dt);
  t0 = bench::now_ns();
  split->observer += t0 - t1;
  *wrench = damped_wrench(Jw, observer.residual, c.settings.wrench_damping);
  split->wrench += bench::now_ns() - t0;
}

double thread_cpu_ns() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e9 + static_cast<double>(ts.tv_nsec);
}

struct PartTimes {
  std::vector<double> estimation, impedance, ik, paradigm, other;
  std::vector<double> kinematics, observer, wrench;
  void reserve(size_t n) {
    for (std::vector<double>* v : {&kinematics, &observer, &wrench, &other}) v->reserve(n);
    estimation.reserve(n);
    impedance.reserve(n);
    ik.reserve(n);
    paradigm.reserve(n);
  }
};

// Times the parts of the tick `in` on scratch copies, then advances `c` with assist_tick.
void time_parts(AssistController& c, const hal_input_frame& in, hal_output_frame& out, PartTimes* t) {
  static MomentumObserver observers[kArmCount];
  static ImpedanceController impedance[kPairCount];
  static SlaveIk ik[kPairCount];
  static ParadigmMemory memory[kPairCount];
  static ImpedanceArmTerms master_terms[kPairCount];
  for (int a = 0; a < kArmCount; ++a) observers[a] = c.observer[a];
  Vec6 wrench;
  EstimationSplit split;
  double t0 = bench::now_ns();
  for (int a = 0; a < kArmCount; ++a) {
    estimate_arm(c, a, in.arm[a], observers[a], master_terms[a < kPairCount ? a : 0], &wrench, &split);
  }
  t->estimation.push_back(bench::now_ns() - t0);
  t->kinematics.push_back(split.kinematics);
  t->observer.push_back(split.observer);
  t->wrench.push_back(split.wrench);

  // Impedance and IK after the previous tick's reading and command (same cost as this tick's).
  bool have_reading = c.reading[0].valid && c.reading[1].valid && c.reading[2].valid && c.reading[3].valid;
  if (have_reading) {
    for (int p = 0; p < kPairCount; ++p) impedance[p] = c.impedance[p];
    t0 = bench::now_ns();
    for (int p = 0; p < kPairCount; ++p) {
      ImpedanceReference ref;
      if (c.engaged[p]) ref = impedance_reference(c.command[p], &c.stiffness[p]);
      ImpedanceOutput result;
      impedance_step_with_terms(impedance[p], c.arms->model[p], c.master_terms[p], c.reading[p].qd, ref, c.dt, result);
    }
    t->impedance.push_back(bench::now_ns() - t0);

    for (int p = 0; p < kPairCount; ++p) ik[p] = c.ik[p];
    t0 = bench::now_ns();
    for (int p = 0; p < kPairCount; ++p) {
      const int a = p + 2;
      if (!ik[p].initialized) slave_ik_reset(ik[p], c.reading[a].q);
      const bool move = c.engaged[p] && !c.command[p].slave_hold;
      const Vec6 twist = move ? twist_world_to_base(c.arms->base_in_world[a], c.command[p].slave_twist) : Vec6(Vec6::Zero());
      SlaveIkOutput result;
      slave_ik_step(ik[p], c.arms->model[a], c.arms->workspace[a], c.reading[a].q, twist, move ? c.command[p].jaw_rate : 0.0,
                    c.dt, result);
    }
    t->ik.push_back(bench::now_ns() - t0);

    for (int p = 0; p < kPairCount; ++p) memory[p] = c.memory[p];
    const bool extracting = c.fsm.state == FsmState::kExtractionActive;
    t0 = bench::now_ns();
    for (int p = 0; p < kPairCount; ++p) {
      if (!c.engaged[p]) continue;
      const StitchPlan& plan = c.plan[extracting && p == 1 ? 1 : 0];
      const PairCommand cmd = paradigm_ops(c.running[p]).step(c.pair_params[p], plan, assist_pair_state(c, p, in), &memory[p]);
      g_sink = g_sink + cmd.sigma;
    }
    t->paradigm.push_back(bench::now_ns() - t0);
  }
  t0 = bench::now_ns();
  assist_tick(&c, in, out);
  const double whole = bench::now_ns() - t0;
  // The rest of this very tick: FSM, console, force fusion, adaptation, plans, metrics, checks.
  if (have_reading) {
    t->other.push_back(whole - t->estimation.back() - t->impedance.back() - t->ik.back() - t->paradigm.back());
  }
}

// The collision monitor alone (collision_limit_frame: both PSMs, every pair, the regions of
// config/default.json with the phantom's opening where the assist puts it), per call, on three
// sets of frames:
//   psms_apart: the recorded insertion (PSM2 idle, far from PSM1: the bounding spheres skip most
//     pairs), each PSM commanded where it is measured;
//   psms_close: the PSMs placed close, insertion 0.10 m (the shafts far above the phantom), the
//     least distance swept between about 4.5 and 6 mm: every PSM-PSM pair the spheres cannot skip
//     reaches the narrow phase, none under the margin, so nothing is scaled (the steady cost of a
//     near approach; the bench fails if any frame is scaled);
//   scaling: the same pose 3.3 mm apart, each frame commanded 10 mrad of outer_yaw closer on each
//     PSM, which would cross the 3 mm margin: every frame is scaled (the bisection's cost).
// Goal (the issue's, for the first two): 3 us median, 6 us p99.
constexpr double kCollisionGoalMedianNs = 3000.0;
constexpr double kCollisionGoalP99Ns = 6000.0;

// The theta nearest 0 (PSM1 outer_yaw -theta, PSM2 +theta, insertion `insertion`) at which some
// pair is under `distance`, searched towards +-`limit` on both sides (which side brings the PSMs
// together depends on their mounts: with config/default.json's of session 10 the negative one,
// near -0.25 rad; the positive side does not come within 4.5 mm before the joint limit). NAN when
// neither does.
double theta_at_distance(CollisionMonitorState& monitor, int dof, double insertion, double distance, double limit) {
  JointVector q[kCollisionArms];
  for (double magnitude = 0.0; magnitude < limit; magnitude += 1e-5) {
    for (double theta : {magnitude, -magnitude}) {
      for (int a = 0; a < kCollisionArms; ++a) {
        q[a] = JointVector::Zero(dof);
        q[a][0] = a == 0 ? -theta : theta;
        q[a][2] = insertion;
      }
      if (!collision_all_clear(monitor, q, distance, nullptr)) return theta;
    }
  }
  return NAN;
}

// Frames with both PSMs measured at outer_yaw -+theta(f) and commanded `step` rad closer each.
void symmetric_frames(int dof, double insertion, double step, const std::function<double(int)>& theta,
                      std::vector<hal_input_frame>* in, std::vector<hal_output_frame>* out) {
  in->assign(kFrames, hal_input_frame{});
  out->assign(kFrames, hal_output_frame{});
  for (int f = 0; f < kFrames; ++f) {
    for (int a = 0; a < kCollisionArms; ++a) {
      const int arm = HAL_ARM_PSM1 + a;
      hal_arm_input& arm_in = (*in)[f].arm[arm];
      arm_in.present = 1;
      arm_in.axis_count = static_cast<uint8_t>(dof);
      arm_in.position[0] = a == 0 ? -theta(f) : theta(f);
      arm_in.position[2] = insertion;
      hal_arm_output& arm_out = (*out)[f].arm[arm];
      arm_out.mode = HAL_MODE_POSITION;
      for (int i = 0; i < dof; ++i) arm_out.position[i] = arm_in.position[i];
      arm_out.position[0] += a == 0 ? -step : step;
    }
  }
}

bool time_collision(const Recording& rec, std::vector<bench::Figure>* figures, std::string* error) {
  const AssistRig& rig = *rec.rig;
  AssistSettings settings;
  if (!assist_settings_from(rig.config, &settings, error)) return false;
  settings.collision.enabled = true;  // off in config/default.json (docs/ARCHITECTURE.md)
  static CollisionMonitorState monitor;
  if (!collision_monitor_init(monitor, rig.arms.model[HAL_ARM_PSM1], rig.arms.base_in_world[HAL_ARM_PSM1],
                              rig.arms.model[HAL_ARM_PSM2], rig.arms.base_in_world[HAL_ARM_PSM2], settings.collision,
                              error)) {
    return false;
  }
  const int dof = rig.arms.model[HAL_ARM_PSM1].dof;
  constexpr double kCloseInsertion = 0.10;
  const double limit = rig.arms.model[HAL_ARM_PSM1].position_max[0];
  const double near = theta_at_distance(monitor, dof, kCloseInsertion, 0.0045, limit);
  const double scaling_theta = theta_at_distance(monitor, dof, kCloseInsertion, 0.0033, limit);
  if (!std::isfinite(near) || !std::isfinite(scaling_theta)) {
    *error = "the PSMs do not come within 4.5 mm of each other at any outer yaw";
    return false;
  }
  const double closer = near < 0.0 ? -1.0 : 1.0;  // the sign of theta that brings them together
  std::vector<hal_input_frame> close, scaling;
  std::vector<hal_output_frame> close_out, scaling_out;
  symmetric_frames(dof, kCloseInsertion, closer * 1e-5,
                   [&](int f) { return near - closer * (0.0025 - 0.002 * std::sin(2.0 * M_PI * f / 1000.0)); }, &close,
                   &close_out);
  symmetric_frames(dof, kCloseInsertion, closer * 1e-2, [&](int) { return scaling_theta - closer * 1e-5; }, &scaling,
                   &scaling_out);
  // The recorded insertion's stitch: the phantom is open around it, as in the assist's tick.
  collision_set_opening(monitor, assist_phantom_opening_center(*rec.snapshot));
  // Apart: the recorded frames, each PSM commanded where it is measured.
  std::vector<hal_output_frame> apart_out(kFrames);
  for (int f = 0; f < kFrames; ++f) {
    for (int a = 0; a < kCollisionArms; ++a) {
      const int arm = HAL_ARM_PSM1 + a;
      apart_out[f].arm[arm].mode = HAL_MODE_POSITION;
      for (int i = 0; i < dof; ++i) apart_out[f].arm[arm].position[i] = rec.frames[f].arm[arm].position[i];
    }
  }
  struct Set {
    const char* name;
    const std::vector<hal_input_frame>* in;
    const std::vector<hal_output_frame>* out;
    bool every_frame_scaled;  // what the set is built for: no frame scaled, or every one
  } sets[] = {{"collision.psms_apart", &rec.frames, &apart_out, false},
              {"collision.psms_close", &close, &close_out, false},
              {"collision.scaling", &scaling, &scaling_out, true}};
  uint64_t allocations = 0;
  for (const Set& set : sets) {
    std::vector<double> ns;
    ns.reserve(static_cast<size_t>(kFrames) * kPasses);
    int outcomes = 0;
    const uint64_t tests0 = monitor.narrow_phase_tests;
    const uint64_t bounds0 = monitor.bound_decisions;
    for (int pass = -1; pass < kPasses; ++pass) {
      const test_support::AllocationScope scope;
      for (int f = 0; f < kFrames; ++f) {
        hal_output_frame out = (*set.out)[f];
        CollisionFinding finding;
        const double t0 = bench::now_ns();
        const CollisionOutcome o = collision_limit_frame(&monitor, (*set.in)[f], out, &finding);
        const double t1 = bench::now_ns();
        if (pass >= 0) ns.push_back(t1 - t0);
        if (o != CollisionOutcome::kClear) ++outcomes;
      }
      allocations += scope.allocations();
    }
    const double checks = static_cast<double>(kFrames) * (kPasses + 1);
    const double median = bench::median(ns), p99 = bench::percentile(ns, 99.0);
    const std::string name = set.name;
    if (set.every_frame_scaled) {  // the goal is the checks'; a scaling is a fault's cost
      figures->push_back({name + ".median", "ns", median, "", NAN, NAN});
      figures->push_back({name + ".p99", "ns", p99, "", NAN, NAN});
    } else {
      figures->push_back({name + ".median", "ns", median, "goal", kCollisionGoalMedianNs, median / kCollisionGoalMedianNs});
      figures->push_back({name + ".p99", "ns", p99, "goal", kCollisionGoalP99Ns, p99 / kCollisionGoalP99Ns});
    }
    figures->push_back({name + ".narrow_phase_per_check", "count",
                        static_cast<double>(monitor.narrow_phase_tests - tests0) / checks, "", NAN, NAN});
    figures->push_back({name + ".bound_decided_per_check", "count",
                        static_cast<double>(monitor.bound_decisions - bounds0) / checks, "", NAN, NAN});
    figures->push_back({name + ".scaled_or_refused", "count", static_cast<double>(outcomes), "", NAN, NAN});
    const double expected = set.every_frame_scaled ? checks : 0.0;
    if (static_cast<double>(outcomes) != expected) {
      *error = name + ": " + std::to_string(outcomes) + " of " + std::to_string(static_cast<int>(checks)) +
               " checks scaled or refused, the set is built for " + std::to_string(static_cast<int>(expected));
      return false;
    }
  }
  figures->push_back({"collision.allocations", "count", static_cast<double>(allocations), "", NAN, NAN});
  if (allocations != 0) {
    *error = "the collision monitor allocated";
    return false;
  }
  return true;
}

// The safety stage's plausibility check alone (core/safety/plausibility.h), per call on every
// recorded frame of each paradigm with the output frame assist_tick made of it (both MTMs' forward
// dynamics, both PSMs' forward kinematics twice): plausibility.check.median / .p99, no goal; none
// of the frames may be refused (they are normal stitches), nothing may allocate.
bool time_plausibility(const std::vector<Recording>& recordings, std::vector<bench::Figure>* figures, std::string* error) {
  std::vector<double> ns;
  ns.reserve(recordings.size() * kFrames * kPasses);
  uint64_t allocations = 0, refusals = 0;
  auto work = std::make_unique<AssistController>();
  static PlausibilityCheck check;
  std::vector<hal_output_frame> outs(kFrames);
  for (const Recording& rec : recordings) {
    *work = *rec.snapshot;
    for (int f = 0; f < kFrames; ++f) assist_tick(work.get(), rec.frames[f], outs[f]);
    for (int pass = -1; pass < kPasses; ++pass) {
      check = rec.snapshot->plausibility;
      // Alone: the tool tips in its own workspaces (in the tick it asks the monitor's kinematics).
      for (KinematicsMemo*& memo : check.tip_kinematics) memo = nullptr;
      const test_support::AllocationScope scope;
      for (int f = 0; f < kFrames; ++f) {
        PlausibilityFinding finding;
        const double t0 = bench::now_ns();
        const bool plausible = check_plausibility(check, rec.frames[f], outs[f], &finding);
        const double t1 = bench::now_ns();
        if (pass >= 0) ns.push_back(t1 - t0);
        refusals += !plausible;
      }
      allocations += scope.allocations();
    }
  }
  figures->push_back({"plausibility.check.median", "ns", bench::median(ns), "", NAN, NAN});
  figures->push_back({"plausibility.check.p99", "ns", bench::percentile(ns, 99.0), "", NAN, NAN});
  figures->push_back({"plausibility.refusals", "count", static_cast<double>(refusals), "", NAN, NAN});
  figures->push_back({"plausibility.allocations", "count", static_cast<double>(allocations), "", NAN, NAN});
  if (refusals != 0 || allocations != 0) {
    *error = std::to_string(refusals) + " normal frames refused, " + std::to_string(allocations) + " allocations";
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string out_dir = bench::out_dir_from_args(argc, argv);
  std::vector<Recording> recordings(kKindCount);
  for (int k = 0; k < kKindCount; ++k) {
    std::string error;
    if (!record(kKinds[k], &recordings[k], &error)) {
      std::fprintf(stderr, "bench_tick: recording %s: %s\n", paradigm_name(kKinds[k]), error.c_str());
      return 1;
    }
  }

  std::vector<bench::Figure> figures;
  std::vector<double> all;
  all.reserve(static_cast<size_t>(kKindCount) * kFrames * kPasses);
  uint64_t allocations = 0;
  bool deterministic = true;
  double cpu_ns = 0.0, cpu_ticks = 0.0;
  std::vector<double> cpu_tick_ns, best_of_passes;
  best_of_passes.reserve(static_cast<size_t>(kKindCount) * kFrames);
  cpu_tick_ns.reserve(static_cast<size_t>(kKindCount) * kFrames);
  auto work = std::make_unique<AssistController>();
  static hal_output_frame out;
  PartTimes parts_all;
  parts_all.reserve(static_cast<size_t>(kKindCount) * kFrames);
  for (int k = 0; k < kKindCount; ++k) {
    Recording& rec = recordings[k];
    std::vector<double> tick_ns;
    tick_ns.reserve(static_cast<size_t>(kFrames) * kPasses);
    // Warm-up pass (caches, branch predictors), then the timed ones.
    for (int pass = -1; pass < kPasses; ++pass) {
      *work = *rec.snapshot;
      const test_support::AllocationScope scope;
      const double cpu0 = thread_cpu_ns();
      for (const hal_input_frame& frame : rec.frames) {
        const double t0 = bench::now_ns();
        assist_tick(work.get(), frame, out);
        const double t1 = bench::now_ns();
        if (pass >= 0) tick_ns.push_back(t1 - t0);
      }
      if (pass >= 0) {
        cpu_ns += thread_cpu_ns() - cpu0;
        cpu_ticks += static_cast<double>(rec.frames.size());
      }
      allocations += scope.allocations();
      if (work->status.sigma != rec.live_sigma || work->fsm.state != rec.live_state) deterministic = false;
    }
    // Thread CPU time of each tick (a system call each side: a diagnostic pass, not the figure).
    *work = *rec.snapshot;
    for (const hal_input_frame& frame : rec.frames) {
      const double c0 = thread_cpu_ns();
      assist_tick(work.get(), frame, out);
      cpu_tick_ns.push_back(thread_cpu_ns() - c0);
    }
    // Parts.
    PartTimes parts;
    parts.reserve(kFrames);
    *work = *rec.snapshot;
    for (const hal_input_frame& frame : rec.frames) time_parts(*work, frame, out, &parts);
    for (double x : parts.estimation) parts_all.estimation.push_back(x);
    for (double x : parts.impedance) parts_all.impedance.push_back(x);
    for (double x : parts.ik) parts_all.ik.push_back(x);
    for (double x : parts.paradigm) parts_all.paradigm.push_back(x);
    for (double x : parts.other) parts_all.other.push_back(x);
    for (double x : parts.kinematics) parts_all.kinematics.push_back(x);
    for (double x : parts.observer) parts_all.observer.push_back(x);
    for (double x : parts.wrench) parts_all.wrench.push_back(x);

    // Per tick, the fastest of the passes: a tick slow in every pass is slow by its own work, one
    // slow in a single pass was preempted (the machine is shared).
    for (int f = 0; f < kFrames; ++f) {
      double best = tick_ns[f];
      for (int pass = 1; pass < kPasses; ++pass) best = std::fmin(best, tick_ns[static_cast<size_t>(pass) * kFrames + f]);
      best_of_passes.push_back(best);
    }
    const std::string name = std::string("tick.") + paradigm_name(rec.kind);
    const double median = bench::median(tick_ns), p99 = bench::percentile(tick_ns, 99.0);
    figures.push_back({name + ".median", "ns", median, "goal", kGoalMedianNs, median / kGoalMedianNs});
    figures.push_back({name + ".p99", "ns", p99, "goal", kGoalP99Ns, p99 / kGoalP99Ns});
    const double est = bench::median(parts.estimation), imp = bench::median(parts.impedance);
    const double ikm = bench::median(parts.ik), par = bench::median(parts.paradigm);
    figures.push_back({name + ".part.estimation.median", "ns", est, "", NAN, NAN});
    figures.push_back({name + ".part.impedance.median", "ns", imp, "", NAN, NAN});
    figures.push_back({name + ".part.slave_ik.median", "ns", ikm, "", NAN, NAN});
    figures.push_back({name + ".part.paradigm.median", "ns", par, "", NAN, NAN});
    figures.push_back({name + ".part.other.median", "ns", bench::median(parts.other), "", NAN, NAN});
    for (double x : tick_ns) all.push_back(x);
  }
  const double median = bench::median(all), p99 = bench::percentile(all, 99.0);
  figures.push_back({"tick.all.median", "ns", median, "goal", kGoalMedianNs, median / kGoalMedianNs});
  figures.push_back({"tick.all.p99", "ns", p99, "goal", kGoalP99Ns, p99 / kGoalP99Ns});
  figures.push_back({"tick.all.max", "ns", bench::percentile(all, 100.0), "", NAN, NAN});
  // Thread CPU time per tick (includes the clock reads): what the tick costs when not preempted.
  figures.push_back({"tick.all.best_of_passes.median", "ns", bench::median(best_of_passes), "", NAN, NAN});
  figures.push_back({"tick.all.best_of_passes.p99", "ns", bench::percentile(best_of_passes, 99.0), "", NAN, NAN});
  figures.push_back({"tick.all.cpu_mean", "ns", cpu_ns / cpu_ticks, "", NAN, NAN});
  figures.push_back({"tick.all.cpu_median", "ns", bench::median(cpu_tick_ns), "", NAN, NAN});
  figures.push_back({"tick.all.cpu_p99", "ns", bench::percentile(cpu_tick_ns, 99.0), "", NAN, NAN});
  figures.push_back({"tick.part.estimation.median", "ns", bench::median(parts_all.estimation), "", NAN, NAN});
  figures.push_back({"tick.part.estimation.p99", "ns", bench::percentile(parts_all.estimation, 99.0), "", NAN, NAN});
  figures.push_back({"tick.part.estimation.kinematics.median", "ns", bench::median(parts_all.kinematics), "", NAN, NAN});
  figures.push_back({"tick.part.estimation.observer.median", "ns", bench::median(parts_all.observer), "", NAN, NAN});
  figures.push_back({"tick.part.estimation.residual_wrench.median", "ns", bench::median(parts_all.wrench), "", NAN, NAN});
  figures.push_back({"tick.part.impedance.median", "ns", bench::median(parts_all.impedance), "", NAN, NAN});
  figures.push_back({"tick.part.impedance.p99", "ns", bench::percentile(parts_all.impedance, 99.0), "", NAN, NAN});
  figures.push_back({"tick.part.slave_ik.median", "ns", bench::median(parts_all.ik), "", NAN, NAN});
  figures.push_back({"tick.part.slave_ik.p99", "ns", bench::percentile(parts_all.ik, 99.0), "", NAN, NAN});
  figures.push_back({"tick.part.paradigm.median", "ns", bench::median(parts_all.paradigm), "", NAN, NAN});
  figures.push_back({"tick.part.paradigm.p99", "ns", bench::percentile(parts_all.paradigm, 99.0), "", NAN, NAN});
  figures.push_back({"tick.part.other.median", "ns", bench::median(parts_all.other), "", NAN, NAN});
  figures.push_back({"tick.allocations", "count", static_cast<double>(allocations), "", NAN, NAN});

  {
    // The tick at the dVRK's servo rate (1.5 kHz): replayed like the others, against the period.
    Recording rec;
    std::string error;
    if (!record_teleop_1500(&rec, &error)) {
      std::fprintf(stderr, "bench_tick: recording at 1.5 kHz: %s\n", error.c_str());
      return 1;
    }
    std::vector<double> tick_ns;
    tick_ns.reserve(static_cast<size_t>(kFrames1500) * kPasses);
    for (int pass = -1; pass < kPasses; ++pass) {
      *work = *rec.snapshot;
      const test_support::AllocationScope scope;
      for (const hal_input_frame& frame : rec.frames) {
        const double t0 = bench::now_ns();
        assist_tick(work.get(), frame, out);
        const double t1 = bench::now_ns();
        if (pass >= 0) tick_ns.push_back(t1 - t0);
      }
      allocations += scope.allocations();
    }
    const double period_ns = 1e9 / 1500.0;
    const double m = bench::median(tick_ns), p = bench::percentile(tick_ns, 99.0);
    figures.push_back({"tick.1500hz.telemanipulation.median", "ns", m, "goal", kGoalMedianNs, m / kGoalMedianNs});
    figures.push_back({"tick.1500hz.telemanipulation.p99", "ns", p, "goal", kGoalP99Ns, p / kGoalP99Ns});
    figures.push_back({"tick.1500hz.telemanipulation.p99_of_period", "ns", p, "period", period_ns, p / period_ns});
  }

  {
    std::string error;
    if (!time_collision(recordings[0], &figures, &error)) {
      std::fprintf(stderr, "bench_tick: collision monitor: %s\n", error.c_str());
      return 1;
    }
    if (!time_plausibility(recordings, &figures, &error)) {
      std::fprintf(stderr, "bench_tick: plausibility check: %s\n", error.c_str());
      return 1;
    }
  }

  std::printf("bench_tick: assist_tick replayed on %d recorded frames per paradigm x %d passes (2 MTMs, 2 PSMs, "
              "insertion; simulation excluded)%s\n",
              kFrames, kPasses, deterministic ? "" : " -- WARNING: the replay diverged from the recorded run");
  bench::print_figures(figures);
  if (!bench::write_figures(out_dir + "/tick.json", figures)) return 1;
  if (allocations != 0) {
    std::fprintf(stderr, "bench_tick: %llu allocations in assist_tick\n", static_cast<unsigned long long>(allocations));
    return 1;
  }
  return 0;
}
