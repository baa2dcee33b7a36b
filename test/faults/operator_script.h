// The fault matrix's operator (test/faults/fault_matrix.h): the script that takes the
// controller from start-up into a state of the password FSM with the pedals and grippers only,
// as a person types the passwords, and the loop that carries it out on a rig.
#pragma once

#include <cstdint>
#include <vector>

#include "core/assist/assist_controller.h"
#include "core/fsm/password_fsm.h"
#include "sim_hal/operator.h"
#include "test/faults/fault_rigs.h"

namespace suture::faults {

// ---------------------------------------------------------------------------------------------
// Getting to a state: the operator's script (times from the start), as a person types passwords.

struct OperatorAction {
  int64_t at_ms;
  enum Kind : uint8_t { kGripper, kPress, kRelease, kSelectStitch } kind;
  sim::Hand hand = sim::Hand::kRight;
  double angle = 0.0;
  sim::Pedal pedal = sim::Pedal::kCoag;
};

struct Script {
  std::vector<OperatorAction> actions;
  int64_t t = 0;
  bool coag_down = false;
  void gripper(sim::Hand h, double a) { actions.push_back({t, OperatorAction::kGripper, h, a, sim::Pedal::kCoag}); }
  void squeeze(sim::Hand h) {
    // Closed long enough for the gripper (50 ms lag) to pass the closed threshold, open again.
    gripper(h, 0.0);
    t += 120;
    gripper(h, 0.8);
    t += 120;
  }
  void type(const char* password) {
    for (const char* c = password; *c; ++c) squeeze(*c == 'R' ? sim::Hand::kRight : sim::Hand::kLeft);
  }
  void pedal(sim::Pedal p, bool down) {
    actions.push_back({t, down ? OperatorAction::kPress : OperatorAction::kRelease, sim::Hand::kRight, 0.0, p});
    t += 20;
  }
  void coag(bool down) {
    pedal(sim::Pedal::kCoag, down);
    coag_down = down;
  }
  void select_stitch() {
    type("RL");
    coag(true);
    actions.push_back({t, OperatorAction::kSelectStitch, sim::Hand::kRight, 0.0, sim::Pedal::kCoag});
    t += 20;
    coag(false);
  }
};

// The script that takes the controller from start-up into `state` (for the fault state: into
// extraction first; the rig's prime fault does the rest).
inline Script script_to(FsmState state) {
  Script s;
  s.gripper(sim::Hand::kRight, 0.8);
  s.gripper(sim::Hand::kLeft, 0.8);
  s.t = 200;
  switch (state) {
    case FsmState::kTeleopIdle:
    case FsmState::kFault:
      break;
    case FsmState::kTeleopActive:
      s.coag(true);
      break;
    case FsmState::kSelectionArmed:
      s.type("RL");
      break;
    case FsmState::kSelectionActive:
      s.type("RL");
      s.coag(true);
      break;
    case FsmState::kInsertionArmed:
      s.select_stitch();
      s.type("RR");
      break;
    case FsmState::kInsertionActive:
      s.select_stitch();
      s.type("RR");
      s.coag(true);
      break;
    case FsmState::kExtractionArmed:
      s.select_stitch();
      s.type("LL");
      break;
    case FsmState::kExtractionActive:
      s.select_stitch();
      s.type("LL");
      s.coag(true);
      break;
    case FsmState::kInsertionRegrasp:
      s.select_stitch();
      s.type("RR");
      s.coag(true);
      s.t += 100;
      s.gripper(sim::Hand::kRight, 0.0);  // the operator's grip on the needle...
      s.t += 150;
      s.gripper(sim::Hand::kRight, 0.8);  // ...let go: regrasp
      s.t += 150;
      break;
    case FsmState::kExtractionRegrasp:
      s.select_stitch();
      s.type("LL");
      s.coag(true);
      s.t += 100;
      s.gripper(sim::Hand::kLeft, 0.0);  // the operator's grip on the needle...
      s.t += 150;
      s.gripper(sim::Hand::kLeft, 0.8);  // ...let go: regrasp
      s.t += 150;
      break;
    default:
      break;
  }
  s.t += 50;
  return s;
}

inline void schedule(Rig& rig, const Script& script, int64_t t0_ns) {
  for (const OperatorAction& a : script.actions) {
    const int64_t at = t0_ns + a.at_ms * kMs;
    switch (a.kind) {
      case OperatorAction::kGripper:
        rig.set_gripper(a.hand, a.angle, at);
        break;
      case OperatorAction::kPress:
        rig.pedal(a.pedal, true, at);
        break;
      case OperatorAction::kRelease:
        rig.pedal(a.pedal, false, at);
        break;
      case OperatorAction::kSelectStitch:
        break;  // the controller's, between ticks
    }
  }
}

// Runs the loop until the rig's clock reaches t_ns, carrying out the stitch selections due.
inline void run_until(Rig& rig, const Script& script, int64_t t0_ns, int64_t t_ns, size_t* next_action,
               const StitchSelection& selection) {
  while (rig.now_ns() < t_ns) {
    while (*next_action < script.actions.size() && t0_ns + script.actions[*next_action].at_ms * kMs <= rig.now_ns()) {
      if (script.actions[*next_action].kind == OperatorAction::kSelectStitch) assist_select_stitch(rig.assist, selection);
      ++*next_action;
    }
    rig.step();
  }
}

}  // namespace suture::faults
