// The gripper-password state machine of Sec. IV-A (Fig. 5) as a table of
//   (state, event, guard) -> (next state, action)
// kTransitions in password_fsm.cpp is the only place transitions exist; step() walks it in
// order and takes the first row whose state and event match and whose guard holds.
//
// Modes: telemanipulation, stitch selection, needle insertion, needle extraction. With the coag
// pedal up (CP = 0) the operator types a password as a sequence of right (R) and left (L)
// gripper closures; a complete password arms its mode. Pressing coag (CP = 1) runs the armed
// mode, or telemanipulation when none is armed; releasing coag stops it and returns to
// telemanipulation. During insertion and extraction the operator regrasps as a surgeon does:
// opening the phase's gripper (right: PSM1 inserts; left: PSM2 extracts) lets go of the needle
// (the tissue holds it) and telemanipulates that PSM back along the arc; closing it takes the
// needle again and the phase's paradigm resumes. Any fault, in any state, goes to kFault, which
// only a reset with coag up and no active fault leaves.
#pragma once

#include <cstdint>
#include <cstdio>

namespace suture {

enum class FsmState : uint8_t {
  kTeleopIdle,        // CP = 0, nothing armed: passwords accepted, slaves hold
  kTeleopActive,      // CP = 1: telemanipulation
  kSelectionArmed,    // selection password typed, waiting for CP = 1
  kSelectionActive,   // CP = 1: touch the insertion then the extraction point
  kInsertionArmed,
  kInsertionActive,   // CP = 1: the configured insertion paradigm runs
  kExtractionArmed,
  kExtractionActive,
  kFault,
  kExtractionRegrasp, // CP = 1, PSM2 let go of the needle mid-extraction: telemanipulated until the
                      // left gripper closes on it again (appended: the states' numbers are on the wire)
  kInsertionRegrasp,  // CP = 1, PSM1 let go of the needle mid-insertion: telemanipulated until the
                      // right gripper closes on it again
  kCount
};

enum class FsmEvent : uint8_t {
  kCoagDown,
  kCoagUp,
  kGripperRight,      // a closure of the right master's gripper
  kGripperLeft,
  kPasswordTimeout,   // no closure for the configured time with a partial password typed
  kStitchAccepted,    // selection recorded both points and the stitch frame was accepted
  kStitchRejected,
  kPhaseComplete,     // the active insertion/extraction reached sigma = 1
  kFault,
  kReset,
  kGripperLeftOpened, // the left master's gripper opened (only raised while extraction runs)
  kGripperRightOpened, // the right master's gripper opened (only raised while insertion runs)
  kCount
};

enum class FsmGuard : uint8_t {
  kAlways,
  kCompletesSelection,   // password buffer + this closure == the selection password
  kCompletesInsertion,
  kCompletesExtraction,
  kExtendsAPassword,     // ... is a proper prefix of some password
  kHasStitch,            // a stitch frame has been accepted
  kNoActiveFault,
  kCount
};

enum class FsmAction : uint8_t {
  kNone,
  kAppendClosure,      // keep typing
  kRejectPassword,     // unknown sequence: clear the buffer, say so
  kClearPassword,      // timeout or armed: clear the buffer
  kStartTeleoperation,
  kStartSelection,
  kStartInsertion,
  kStartExtraction,
  kStopAndHold,        // coag released: the controller stops, slaves hold
  kStoreStitch,
  kRetrySelection,     // stitch refused: forget the points, stay in selection
  kRefuseNoStitch,     // coag pressed for insertion/extraction with no stitch
  kEnterSafeState,
  kLeaveSafeState,
  kReleaseForRegrasp,  // extraction: the needle stays in the tissue, PSM2 telemanipulated to move back
  kRegrasp,            // extraction: the needle taken again further back; the rest of the draw re-planned
  kReleaseForInsertionRegrasp,  // insertion: the needle stays in the tissue, PSM1 telemanipulated to move back
  kInsertionRegrasp,            // insertion: the needle taken again; the rest of the insertion re-planned
  kCount
};

struct FsmTransition {
  FsmState state;
  FsmEvent event;
  FsmGuard guard;
  FsmState next;
  FsmAction action;
};

constexpr int kMaxPasswordLength = 6;

// Passwords as strings of 'R' and 'L', e.g. "RL". No password may be a prefix of another.
struct PasswordSet {
  char selection[kMaxPasswordLength + 1] = "RL";
  char insertion[kMaxPasswordLength + 1] = "RR";
  char extraction[kMaxPasswordLength + 1] = "LL";
};

// Null when the set is usable, else what is wrong with it ("insertion password 'R' is a
// prefix of selection password 'RL'"). Written into `why` (size bytes).
bool validate_passwords(const PasswordSet& passwords, char* why, int size);

struct PasswordFsm {
  FsmState state = FsmState::kTeleopIdle;
  PasswordSet passwords;
  char typed[kMaxPasswordLength + 1] = {};
  int typed_length = 0;
  bool has_stitch = false;
  bool fault_active = false;
  FsmAction last_action = FsmAction::kNone;
  int last_row = -1;  // index of the table row taken by the latest step(), -1 if none matched
};

// Feeds one event; returns the action to carry out (kNone when no row matched: the event is
// ignored in this state). Updates the typed buffer for password actions.
FsmAction fsm_step(PasswordFsm& fsm, FsmEvent event);

const FsmTransition* fsm_table(int* count);
const char* fsm_state_name(FsmState s);
const char* fsm_event_name(FsmEvent e);
const char* fsm_guard_name(FsmGuard g);
const char* fsm_action_name(FsmAction a);
// What the operator should do next in this state, for a display.
const char* fsm_instruction(FsmState s);
// The table as Markdown (docs/state_machine.md holds this output; a test keeps them equal).
void print_fsm_table_markdown(std::FILE* out);

}  // namespace suture
