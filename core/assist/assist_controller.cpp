#include "core/assist/assist_controller.h"

#include <cmath>

#include "core/assist/assist_setup.h"
#include "core/estimation/slave_force.h"
#include "core/loop/control_loop.h"
#include "core/model/dynamics.h"
#include "core/model/kinematics.h"
#include "core/model/momentum.h"

namespace suture {
namespace {

constexpr int master_of(int pair) { return pair; }
constexpr int slave_of(int pair) { return pair + 2; }
constexpr int pair_of_phase(StitchPhase phase) { return phase == StitchPhase::kInsertion ? 0 : 1; }

// Kinematics and estimation of one arm for this tick. false when the reading is unusable.
bool read_arm(AssistController& c, int a, const hal_arm_input& in, uint32_t* faults) {
  ArmReading& r = c.reading[a];
  const RobotModel& model = c.arms->model[a];
  ModelWorkspace& ws = c.arms->workspace[a];
  const Pose& base = c.arms->base_in_world[a];
  r.valid = false;
  if (!in.present) {
    *faults |= kAssistFaultArmMissing;
    return false;
  }
  r.q.resize(model.dof);
  r.qd.resize(model.dof);
  r.effort.resize(model.dof);
  for (int i = 0; i < model.dof; ++i) {
    if (in.axis_status[i] & (HAL_AXIS_ENCODER_FAULT | HAL_AXIS_AMPLIFIER_FAULT)) *faults |= kAssistFaultAxis;
    if (!std::isfinite(in.position[i]) || !std::isfinite(in.velocity[i]) || !std::isfinite(in.effort[i])) {
      *faults |= kAssistFaultNonFinite;
      return false;
    }
    r.q[i] = in.position[i];
    r.qd[i] = in.velocity[i];
    r.effort[i] = in.effort[i];
  }
  forward_kinematics(model, ws, r.q);
  const int tip = c.arms->tip_frame[a];
  const Pose tip_in_base = frame_pose(model, ws, tip);
  r.tip = base * tip_in_base;
  // A master keeps its base-frame pose, Jacobian, g and M for its impedance controller (the
  // handle is its tip frame); a slave's go to scratch. Arms 0 and 1 are the masters (master_of).
  ImpedanceArmTerms* shared = a < kPairCount ? &c.master_terms[a] : nullptr;
  Jacobian local_jacobian;
  Jacobian& J = shared ? shared->jacobian : local_jacobian;
  frame_jacobian(model, ws, tip, JacobianFrame::kWorld, J);
  const int n = model.dof;
  r.jacobian.resize(6, n);
  r.twist.setZero();
  const Mat3& Rb = base.R;
  for (int j = 0; j < n; ++j) {  // base axes to world, and the tip twist J qd
    for (int half = 0; half < 6; half += 3) {
      const double x = J(half, j), y = J(half + 1, j), z = J(half + 2, j);
      for (int row = 0; row < 3; ++row) {
        const double value = Rb(row, 0) * x + Rb(row, 1) * y + Rb(row, 2) * z;
        r.jacobian(half + row, j) = value;
        r.twist[half + row] += value * r.qd[j];
      }
    }
  }

  // The observer sees the joint effort net of the friction the model knows (URDF dynamics).
  JointVector tau_net = r.effort;
  for (int i = 0; i < n; ++i) {
    tau_net[i] -= model.damping[i] * r.qd[i] + model.friction[i] * std::tanh(r.qd[i] / 0.01);
  }
  // The kinematics of r.q are in ws: the observer's pass does not repeat them.
  JointVector momentum, coriolis_transpose_qd, local_gravity;
  JointMatrix* mass = nullptr;
  if (shared) {
    shared->handle = tip_in_base;
    shared->has_mass = !(c.impedance[a].params.apparent_mass > 0.0);  // the passivity bound's M(q)
    if (shared->has_mass) mass = &shared->mass;
  }
  JointVector& gravity = shared ? shared->gravity : local_gravity;
  observer_terms_from_kinematics(model, ws, r.qd, momentum, coriolis_transpose_qd, gravity, mass);
  observer_update_from_terms(c.observer[a], momentum, coriolis_transpose_qd, gravity, tau_net, c.dt);
  r.wrench = damped_wrench(r.jacobian, c.observer[a].residual, c.settings.wrench_damping);
  r.valid = true;
  return true;
}

StitchPlan insertion_plan(const AssistController& c, const Pose& frame) {
  StitchPlan plan;
  plan.frame = frame;
  plan.path = insertion_path(c.settings, c.stitch);
  return plan;
}

void rebuild_plans(AssistController& c) {
  const Pose frame = stitch_adaptation_apply(c.adaptation, c.stitch.frame);
  c.plan[0] = insertion_plan(c, frame);
  c.plan[1] = c.plan[0];
  c.plan[1].path = extraction_path(c.plan[0].path, c.settings.extraction_sweep);
}

}  // namespace

PairState assist_pair_state(const AssistController& c, int pair, const hal_input_frame& in) {
  PairState s;
  const ArmReading& m = c.reading[master_of(pair)];
  const ArmReading& p = c.reading[slave_of(pair)];
  s.dt = c.dt;
  s.master = m.tip;
  s.master_twist = m.twist;
  s.master_wrench = m.wrench;  // the observer's external wrench on the arm is the operator's push
  s.gripper = m.q[HAL_MTM_GRIPPER_AXIS];
  s.clutch = in.console.clutch;
  s.slave_tip = p.tip;
  s.jaw = p.q[HAL_PSM_JAW_AXIS];
  s.needle_tip = needle_tip_world(c.needle_grasp[pair], p.tip);
  s.fixture_stiffness = c.stiffness[pair].k;
  return s;
}

namespace {

void engage_pair(AssistController& c, int pair, ParadigmKind kind, const StitchPlan& plan, const hal_input_frame& in) {
  c.running[pair] = kind;
  c.engaged[pair] = true;
  stiffness_filter_reset(c.stiffness[pair]);
  impedance_reset(c.impedance[pair]);
  slave_ik_reset(c.ik[pair], c.reading[slave_of(pair)].q);
  paradigm_ops(kind).engage(c.pair_params[pair], plan, assist_pair_state(c, pair, in), &c.memory[pair]);
}

void disengage_all(AssistController& c) {
  for (int pair = 0; pair < kPairCount; ++pair) {
    c.engaged[pair] = false;
    stiffness_filter_reset(c.stiffness[pair]);
    c.command[pair] = PairCommand{};
  }
}

// The extracting slave learns where the needle is from the inserting one: the needle has not
// moved since PSM1 released it, so PSM2's grasp is PSM1's belief seen from PSM2's jaw.
void hand_needle_over(AssistController& c) {
  const Pose needle_world = c.reading[slave_of(0)].tip * c.needle_grasp[0].needle_in_tip;
  c.needle_grasp[1] = c.needle_grasp[0];
  c.needle_grasp[1].needle_in_tip = c.reading[slave_of(1)].tip.inverse() * needle_world;
  c.holds_needle[1] = true;
}

void carry_out(AssistController& c, FsmAction action, const hal_input_frame& in) {
  switch (action) {
    case FsmAction::kStartTeleoperation:
      for (int pair = 0; pair < kPairCount; ++pair) {
        engage_pair(c, pair, ParadigmKind::kTelemanipulation, c.plan[0], in);
      }
      break;
    case FsmAction::kStartSelection:
      touch_reset(c.touch);
      engage_pair(c, 0, ParadigmKind::kTelemanipulation, c.plan[0], in);
      break;
    case FsmAction::kStoreStitch:
      c.stitch = c.touch.frame;
      stitch_adaptation_reset(c.adaptation);
      rebuild_plans(c);
      for (int pair = 0; pair < kPairCount; ++pair) {
        for (int k = 0; k < static_cast<int>(ParadigmKind::kCount); ++k) {
          paradigm_ops(static_cast<ParadigmKind>(k)).reset(&c.memory[pair]);
        }
      }
      c.phase_started[0] = c.phase_started[1] = false;
      c.phase_finished[0] = c.phase_finished[1] = false;
      c.status.has_stitch = true;
      break;
    case FsmAction::kStartInsertion:
      if (!c.phase_started[0]) meter_reset(c.meter[0]);
      c.phase_started[0] = true;
      c.status.phase = StitchPhase::kInsertion;
      engage_pair(c, 0, c.settings.insertion_paradigm, c.plan[0], in);
      break;
    case FsmAction::kStartExtraction:
      if (!c.phase_started[1]) {
        meter_reset(c.meter[1]);
        hand_needle_over(c);
      }
      c.phase_started[1] = true;
      c.status.phase = StitchPhase::kExtraction;
      engage_pair(c, 1, c.settings.extraction_paradigm, c.plan[1], in);
      break;
    case FsmAction::kStopAndHold:
      for (int phase = 0; phase < 2; ++phase) {
        if (c.phase_started[phase] && !c.phase_finished[phase]) {
          c.status.metrics[phase] = meter_result(c.meter[phase], false);
        }
      }
      disengage_all(c);
      break;
    case FsmAction::kEnterSafeState:
      disengage_all(c);
      break;
    default:
      break;
  }
}

void master_effort(AssistController& c, int pair, const PairCommand* command, hal_arm_output& out) {
  const int a = master_of(pair);
  const ArmReading& r = c.reading[a];
  ImpedanceReference ref;
  if (command) ref = impedance_reference(*command, &c.stiffness[pair]);
  ImpedanceOutput result;
  if (c.impedance[pair].handle_frame == c.arms->tip_frame[a]) {
    impedance_step_with_terms(c.impedance[pair], c.arms->model[a], c.master_terms[pair], r.qd, ref, c.dt, result);
  } else {
    impedance_step(c.impedance[pair], c.arms->model[a], c.arms->workspace[a], r.q, r.qd, ref, c.dt, result);
  }
  out.mode = HAL_MODE_EFFORT;
  out.amplifier_enable = 1;
  for (int i = 0; i < c.arms->model[a].dof; ++i) out.effort[i] = result.tau[i];
}

void slave_position(AssistController& c, int pair, const Vec6* twist_world, double jaw_rate, hal_arm_output& out) {
  const int a = slave_of(pair);
  const RobotModel& model = c.arms->model[a];
  if (!c.ik[pair].initialized) slave_ik_reset(c.ik[pair], c.reading[a].q);
  SlaveIkOutput result;
  const Vec6 twist_base =
      twist_world ? twist_world_to_base(c.arms->base_in_world[a], *twist_world) : Vec6(Vec6::Zero());
  slave_ik_step(c.ik[pair], model, c.arms->workspace[a], c.reading[a].q, twist_base, twist_world ? jaw_rate : 0.0,
                c.dt, result);
  out.mode = HAL_MODE_POSITION;
  out.amplifier_enable = 1;
  for (int i = 0; i < model.dof; ++i) {
    out.position[i] = result.setpoint[i];
    out.velocity[i] = result.velocity[i];
    out.effort[i] = 0.0;
  }
}

// The jaw rate the slave IK integrates. A telemanipulated jaw follows its target (the gripper,
// rate limited by the paradigm): the IK clamps the rate to the jaw's velocity limit, so
// integrating the paradigm's rate alone would leave the set-point behind the target for good
// whenever the gripper moves faster than the jaw may (a quick squeeze left PSM2's jaw 0.2 rad
// open, above the grasp threshold). The other paradigms hold the jaw (rate 0): their set-point
// stays where it is, which keeps the squeeze on a grasped needle.
double slave_jaw_rate(const AssistController& c, int pair, const PairCommand& cmd) {
  const int jaw = c.ik[pair].jaw_joint;
  if (c.running[pair] != ParadigmKind::kTelemanipulation || jaw < 0 || !c.ik[pair].initialized || c.dt <= 0.0 ||
      cmd.slave_hold) {
    return cmd.jaw_rate;
  }
  return (cmd.jaw_target - c.ik[pair].setpoint[jaw]) / c.dt;
}

// Before the first engage, the masters' handle orientation is taken as aligned with the slaves'
// tool tips (the operator starts with the handles matching the instruments, as on the dVRK).
void align_handles(AssistController& c) {
  for (int pair = 0; pair < kPairCount; ++pair) {
    c.pair_params[pair].telemanipulation.handle_to_tip =
        c.reading[master_of(pair)].tip.R.transpose() * c.reading[slave_of(pair)].tip.R;
  }
  c.aligned_at_start = true;
}

void record_metrics(AssistController& c, int pair) {
  const int phase = pair;  // pair 0 inserts, pair 1 extracts
  const Pose tip = needle_tip_world(c.needle_grasp[pair], c.reading[slave_of(pair)].tip);
  const Vec3 in_stitch = c.plan[phase].frame.inverse() * tip.p;
  c.status.needle_tip = tip;
  c.status.path_error = distance_to_path(c.plan[phase].path, in_stitch);
  c.status.out_of_tangent_force = out_of_tangent_force(tip.R, c.status.slave_force[pair]);
  meter_sample(c.meter[phase], c.dt, c.status.out_of_tangent_force, c.status.path_error);
}

}  // namespace

NeedlePath extraction_path(const NeedlePath& insertion, double sweep) {
  // start_angle() = beta_b / 2 + beta_i - pi/2 must equal where insertion ends.
  NeedlePath out = insertion;
  const double end_angle = insertion.tip_angle(1.0);
  out.base_angle = 0.0;
  out.insertion_angle = end_angle + M_PI / 2.0;
  out.extraction_angle = sweep - out.insertion_angle;
  return out;
}

StitchRejection assist_select_stitch(AssistController& c, const StitchSelection& selection) {
  if (c.fsm.state != FsmState::kSelectionActive) return StitchRejection::kCoincidentPoints;
  c.touch.selection = selection;
  c.touch.rejection = make_stitch_frame(selection, c.touch.limits, &c.touch.frame);
  const hal_input_frame unused{};
  if (c.touch.rejection != StitchRejection::kNone) {
    carry_out(c, fsm_step(c.fsm, FsmEvent::kStitchRejected), unused);
    return c.touch.rejection;
  }
  c.touch.stage = TouchStage::kDone;
  carry_out(c, fsm_step(c.fsm, FsmEvent::kStitchAccepted), unused);
  return StitchRejection::kNone;
}

bool assist_init(AssistController& c, ArmSet* arms, const AssistSettings& settings, double dt, std::string* error) {
  c.arms = arms;
  c.settings = settings;
  c.dt = dt;
  for (int a = 0; a < kArmCount; ++a) {
    if (!arms->present[a]) {
      *error = std::string("the assistive controller needs all four arms; ") + arm_name(a) + " is absent";
      return false;
    }
    c.observer[a] = MomentumObserver{};
    c.observer[a].gain = settings.observer_gain;
  }
  char why[160];
  if (!validate_passwords(settings.passwords, why, sizeof why)) {
    *error = std::string("passwords: ") + why;
    return false;
  }
  c.fsm = PasswordFsm{};
  c.fsm.passwords = settings.passwords;
  c.console = ConsoleEventDetector{};
  c.console.settings = settings.console;
  c.touch = TouchSelection{};
  c.touch.settings = settings.touch;
  c.touch.limits = settings.stitch;
  c.adaptation = StitchAdaptation{};
  c.adaptation.params = settings.adaptation;
  stitch_adaptation_reset(c.adaptation);
  c.needle_grasp[0] = settings.grasp;
  update_needle_grasp(c.needle_grasp[0]);
  c.needle_grasp[1] = c.needle_grasp[0];
  for (int pair = 0; pair < kPairCount; ++pair) {
    c.pair_params[pair] = settings.paradigms;
    c.stiffness[pair] = StiffnessFilter{};
    c.stiffness[pair].params = settings.stiffness;
    stiffness_filter_reset(c.stiffness[pair]);
    const int m = master_of(pair), s = slave_of(pair);
    if (!impedance_init(c.impedance[pair], arms->model[m], settings.impedance, arms->base_in_world[m],
                        arms->model[m].frame[arms->tip_frame[m]].name)) {
      *error = std::string(arm_name(m)) + ": impedance controller: no handle frame";
      return false;
    }
    c.ik[pair] = SlaveIk{};
    if (!slave_ik_init(c.ik[pair], arms->model[s], arms->workspace[s], settings.ik,
                       arms->model[s].frame[arms->tip_frame[s]].name)) {
      *error = std::string(arm_name(s)) + ": slave IK: the model is not a PSM with an insertion joint";
      return false;
    }
    for (int k = 0; k < static_cast<int>(ParadigmKind::kCount); ++k) {
      paradigm_ops(static_cast<ParadigmKind>(k)).reset(&c.memory[pair]);
    }
  }
  // A controller initialised again starts over: nothing of a previous run's engagement,
  // alignment, needle hand-over or phases carries into the new one.
  c.aligned_at_start = false;
  for (int pair = 0; pair < kPairCount; ++pair) {
    c.running[pair] = ParadigmKind::kTelemanipulation;
    c.engaged[pair] = false;
    c.command[pair] = PairCommand{};
    c.holds_needle[pair] = pair == 0;
  }
  for (int phase = 0; phase < 2; ++phase) {
    c.phase_started[phase] = false;
    c.phase_finished[phase] = false;
  }
  c.status = AssistStatus{};
  c.ticks = 0;
  return true;
}

bool assist_tick(void* context, const hal_input_frame& in, hal_output_frame& out) {
  AssistController& c = *static_cast<AssistController*>(context);
  ++c.ticks;
  uint32_t faults = 0;
  bool readable = true;
  for (int a = 0; a < kArmCount; ++a) readable = read_arm(c, a, in.arm[a], &faults) && readable;
  if (readable && !c.aligned_at_start) align_handles(c);

  // Slave force: trocar components and the observer along the shaft.
  for (int pair = 0; pair < kPairCount && readable; ++pair) {
    const int a = slave_of(pair);
    const Mat3 shaft = c.arms->base_in_world[a].R * c.arms->workspace[a].body_pose[2].R;
    const Vec3 observer_force = c.reading[a].wrench.head<3>();
    const hal_trocar_force& trocar = in.trocar[pair];
    const double xy[2] = {trocar.valid ? trocar.force[0] : 0.0, trocar.valid ? trocar.force[1] : 0.0};
    // forward_kinematics of the slave ran last in read_arm, so body_pose is this tick's.
    c.status.slave_force[pair] = fuse_slave_force(shaft, xy, observer_force);
  }

  c.fsm.fault_active = faults != 0;
  if (faults != 0 && c.fsm.state != FsmState::kFault) carry_out(c, fsm_step(c.fsm, FsmEvent::kFault), in);

  ConsoleSample sample;
  sample.time_ns = in.timestamp_ns;
  sample.coag = in.console.coag;
  sample.camera = in.console.camera;
  sample.reset = in.console.bicoag;
  sample.gripper_right = readable ? c.reading[0].q[HAL_MTM_GRIPPER_AXIS] : 1.0;
  sample.gripper_left = readable ? c.reading[1].q[HAL_MTM_GRIPPER_AXIS] : 1.0;
  const ConsoleEvents events = detect_console_events(c.console, sample, c.fsm.typed_length > 0);
  for (int e = 0; e < events.count; ++e) carry_out(c, fsm_step(c.fsm, events.event[e]), in);

  c.status.faults = faults;
  c.status.state = c.fsm.state;
  c.status.last_action = c.fsm.last_action;
  if (c.fsm.state == FsmState::kFault || !readable) {
    fill_safe_output(in, out);
    return true;
  }

  // Stitch selection by touch with PSM1 while it is telemanipulated.
  if (c.fsm.state == FsmState::kSelectionActive) {
    const TouchResult touched = touch_update(c.touch, c.reading[slave_of(0)].tip, c.status.slave_force[0].norm());
    if (touched == TouchResult::kStitchAccepted) carry_out(c, fsm_step(c.fsm, FsmEvent::kStitchAccepted), in);
    if (touched == TouchResult::kStitchRejected) {
      c.status.last_rejection = c.touch.rejection;
      carry_out(c, fsm_step(c.fsm, FsmEvent::kStitchRejected), in);
    }
  }

  const bool assisting = c.fsm.state == FsmState::kInsertionActive || c.fsm.state == FsmState::kExtractionActive;
  const StitchPhase phase = c.fsm.state == FsmState::kExtractionActive ? StitchPhase::kExtraction : StitchPhase::kInsertion;

  // Stitch pose adaptation from the active master's force, in the shared paradigms.
  if (assisting) {
    const int pair = pair_of_phase(phase);
    const bool shared = c.running[pair] == ParadigmKind::kSharedVirtualFixture ||
                        c.running[pair] == ParadigmKind::kSharedMapping;
    const Pose frame = c.plan[static_cast<int>(phase)].frame;
    const Vec3 push = c.reading[master_of(pair)].wrench.head<3>();  // f_h of eq. (1): the hand on the handle
    stitch_adaptation_step(c.adaptation, force_in_stitch_frame(frame, push), in.console.camera, c.dt, shared);
    if (shared) rebuild_plans(c);
  }

  for (int pair = 0; pair < kPairCount; ++pair) {
    hal_arm_output& master_out = out.arm[master_of(pair)];
    hal_arm_output& slave_out = out.arm[slave_of(pair)];
    if (!c.engaged[pair]) {
      master_effort(c, pair, nullptr, master_out);
      slave_position(c, pair, nullptr, 0.0, slave_out);
      continue;
    }
    const bool phase_pair = assisting && pair == pair_of_phase(phase);
    const double k_target = phase_pair ? stiffness_for_phase(c.settings.stiffness, phase) : 0.0;
    if (k_target > 0.0) stiffness_filter_step(c.stiffness[pair], k_target, c.dt);
    const StitchPlan& plan = c.plan[phase_pair ? static_cast<int>(phase) : 0];
    const PairState state = assist_pair_state(c, pair, in);
    PairCommand& cmd = c.command[pair];
    cmd = paradigm_ops(c.running[pair]).step(c.pair_params[pair], plan, state, &c.memory[pair]);
    if (!cmd.slave_twist.allFinite()) {
      c.status.faults |= kAssistFaultNonFinite;
      carry_out(c, fsm_step(c.fsm, FsmEvent::kFault), in);
      fill_safe_output(in, out);
      return true;
    }
    master_effort(c, pair, &cmd, master_out);
    slave_position(c, pair, cmd.slave_hold ? nullptr : &cmd.slave_twist, slave_jaw_rate(c, pair, cmd), slave_out);
    if (phase_pair) {
      c.status.sigma = cmd.sigma;
      c.status.stiffness = c.stiffness[pair].k;
      c.status.paradigm = c.running[pair];
      const int p = static_cast<int>(phase);
      if (!c.phase_finished[p]) {  // the phase's time and forces end when its path is complete
        record_metrics(c, pair);
        if (cmd.finished) {
          c.phase_finished[p] = true;
          c.status.metrics[p] = meter_result(c.meter[p], true);
          fsm_step(c.fsm, FsmEvent::kPhaseComplete);
        }
      }
    }
  }
  c.status.stitch_frame = c.plan[0].frame;
  c.status.state = c.fsm.state;
  return true;
}

}  // namespace suture
