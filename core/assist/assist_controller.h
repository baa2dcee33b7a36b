// The assistive suturing controller: the whole tick of Fig. 1 for two masters and two slaves.
//
//   read arms (FK, Jacobians) -> estimate (momentum observers, f_h, slave force f_s)
//   -> console events -> password FSM -> the active mode (telemanipulation of both pairs,
//   stitch selection by touch, insertion by MTMR-PSM1 or extraction by MTML-PSM2 with the
//   configured paradigm, stitch adaptation) -> master impedance, slave IK -> metrics
//   -> output frame.
//
// Everything is allocated in AssistController before the loop starts; assist_tick allocates
// nothing. Faults (an axis reporting a fault, a non-finite reading or command) send the FSM to
// kFault, whose output is the safe state (every amplifier off); the bicoag pedal resets once the
// fault has cleared.
#pragma once

#include <string>

#include "core/assist/impedance.h"
#include "core/assist/paradigm.h"
#include "core/assist/slave_ik.h"
#include "core/assist/stiffness_filter.h"
#include "core/assist/stitch_adaptation.h"
#include "core/estimation/momentum_observer.h"
#include "core/fsm/console_events.h"
#include "core/fsm/password_fsm.h"
#include "core/metrics/stitch_metrics.h"
#include "core/robot/arm_set.h"
#include "core/stitch/needle_grasp.h"
#include "core/stitch/touch_selection.h"
#include "hal/hal.h"

namespace suture {

constexpr int kPairCount = 2;  // pair 0: MTMR -> PSM1 (insertion), pair 1: MTML -> PSM2 (extraction)

struct AssistSettings {
  ParadigmKind insertion_paradigm = ParadigmKind::kSharedMapping;
  ParadigmKind extraction_paradigm = ParadigmKind::kSharedMapping;
  PasswordSet passwords;
  ConsoleEventSettings console;
  TouchSettings touch;
  StitchLimits stitch;
  double insertion_angle = 0.15;   // beta_i, rad: path before the insertion point
  double extraction_angle = 0.4;   // beta_e, rad: how far the tip emerges for the other arm (3.5 mm)
  double extraction_sweep = 2.82;  // rad the tip is drawn along the circle during extraction: pi - beta_e + 0.08
  NeedleGrasp grasp;               // how PSM1 holds the needle (the controller's belief)
  ParadigmParams paradigms;
  ImpedanceParams impedance;
  StiffnessFilterParams stiffness;
  StitchAdaptationParams adaptation;
  SlaveIkParams ik;
  double observer_gain = 50.0;     // K_I, 1/s
  double wrench_damping = 1e-3;    // lambda of the damped J^-T
  double success_tolerance_m = 0.002;
};

struct ArmReading {
  bool valid = false;
  JointVector q, qd, effort;
  Pose tip;                     // tip frame in the world
  Vec6 twist = Vec6::Zero();    // tip twist, world
  Jacobian jacobian;            // tip Jacobian, world axes
  Vec6 wrench = Vec6::Zero();   // external wrench at the tip from the observer, world
};

struct AssistStatus {
  FsmState state = FsmState::kTeleopIdle;
  FsmAction last_action = FsmAction::kNone;
  ParadigmKind paradigm = ParadigmKind::kTelemanipulation;
  StitchPhase phase = StitchPhase::kInsertion;
  bool has_stitch = false;
  StitchRejection last_rejection = StitchRejection::kNone;
  double sigma = 0.0;
  double stiffness = 0.0;
  Vec3 slave_force[kPairCount];          // f_s, world
  double out_of_tangent_force = 0.0;     // f_nt of the active slave, N
  double path_error = 0.0;               // m
  Pose needle_tip;                       // the controller's belief, world
  Pose stitch_frame;                     // adapted stitch frame, world
  PhaseMetrics metrics[2];               // latest insertion and extraction; success = the
                                         // paradigm completed the path (the controller cannot
                                         // see the needle leave the tissue: the study judges that)
  uint32_t faults = 0;                   // AssistFault bits
};

enum AssistFault : uint32_t {
  kAssistFaultAxis = 1u << 0,        // an axis reported a fault
  kAssistFaultNonFinite = 1u << 1,   // a reading or a command was not finite
  kAssistFaultArmMissing = 1u << 2,  // a configured arm is absent from the frame
};

struct AssistController {
  ArmSet* arms = nullptr;
  AssistSettings settings;
  double dt = 0.001;

  MomentumObserver observer[kArmCount];
  ArmReading reading[kArmCount];
  // Each master's model terms of this tick (handle pose and Jacobian in its base, g, M) from
  // read_arm's single kinematics and observer pass, for its impedance controller.
  ImpedanceArmTerms master_terms[kPairCount];
  PasswordFsm fsm;
  ConsoleEventDetector console;
  TouchSelection touch;

  StitchFrame stitch;
  StitchAdaptation adaptation;
  StitchPlan plan[2];                      // [phase]: insertion and extraction paths
  ParadigmParams pair_params[kPairCount];  // per pair: telemanipulation's handle_to_tip differs
  ParadigmMemory memory[kPairCount];
  ParadigmKind running[kPairCount] = {ParadigmKind::kTelemanipulation, ParadigmKind::kTelemanipulation};
  bool engaged[kPairCount] = {};
  bool aligned_at_start = false;
  PairCommand command[kPairCount];

  NeedleGrasp needle_grasp[kPairCount];    // needle in each slave's tip frame (belief)
  bool holds_needle[kPairCount] = {true, false};
  ImpedanceController impedance[kPairCount];
  StiffnessFilter stiffness[kPairCount];
  SlaveIk ik[kPairCount];
  PhaseMeter meter[2];
  bool phase_started[2] = {};
  bool phase_finished[2] = {};             // the paradigm reached sigma = 1 in this phase

  AssistStatus status;
  uint64_t ticks = 0;
};

// Start-up: checks the settings and the arms (all four present), sets up the observers, the
// impedance controllers and the slave IK. false with *error saying what is wrong.
bool assist_init(AssistController& controller, ArmSet* arms, const AssistSettings& settings, double dt,
                 std::string* error);

// LoopCallbacks::controller. Always returns true: faults are handled by the FSM's safe state.
bool assist_tick(void* controller, const hal_input_frame& in, hal_output_frame& out);

// Set-up and tests: takes `selection` as if both points had just been touched (the FSM must be
// in stitch selection). Returns kNone when the stitch was accepted and stored.
StitchRejection assist_select_stitch(AssistController& controller, const StitchSelection& selection);

// What a paradigm sees of pair `pair` this tick (valid after assist_tick's reading of the arms).
PairState assist_pair_state(const AssistController& controller, int pair, const hal_input_frame& in);

// The extraction path: the circle of the insertion path, continued from where insertion ends
// by `sweep` rad.
NeedlePath extraction_path(const NeedlePath& insertion, double sweep);

}  // namespace suture
