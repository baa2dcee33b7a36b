#include "core/fsm/password_fsm.h"

#include <cstring>

namespace suture {
namespace {

using S = FsmState;
using E = FsmEvent;
using G = FsmGuard;
using A = FsmAction;

// Password rows are repeated for the idle state and every armed state: typing a new password
// while armed re-arms. Closures while a mode is active are the operator's grip, not a password.
#define PASSWORD_ROWS(state)                                                          \
  {state, E::kGripperRight, G::kCompletesSelection, S::kSelectionArmed, A::kClearPassword},    \
  {state, E::kGripperRight, G::kCompletesInsertion, S::kInsertionArmed, A::kClearPassword},    \
  {state, E::kGripperRight, G::kCompletesExtraction, S::kExtractionArmed, A::kClearPassword},  \
  {state, E::kGripperRight, G::kExtendsAPassword, state, A::kAppendClosure},                   \
  {state, E::kGripperRight, G::kAlways, state, A::kRejectPassword},                            \
  {state, E::kGripperLeft, G::kCompletesSelection, S::kSelectionArmed, A::kClearPassword},     \
  {state, E::kGripperLeft, G::kCompletesInsertion, S::kInsertionArmed, A::kClearPassword},     \
  {state, E::kGripperLeft, G::kCompletesExtraction, S::kExtractionArmed, A::kClearPassword},   \
  {state, E::kGripperLeft, G::kExtendsAPassword, state, A::kAppendClosure},                    \
  {state, E::kGripperLeft, G::kAlways, state, A::kRejectPassword},                             \
  {state, E::kPasswordTimeout, G::kAlways, state, A::kClearPassword}

constexpr FsmTransition kTransitions[] = {
    PASSWORD_ROWS(S::kTeleopIdle),
    {S::kTeleopIdle, E::kCoagDown, G::kAlways, S::kTeleopActive, A::kStartTeleoperation},
    {S::kTeleopActive, E::kCoagUp, G::kAlways, S::kTeleopIdle, A::kStopAndHold},

    PASSWORD_ROWS(S::kSelectionArmed),
    {S::kSelectionArmed, E::kCoagDown, G::kAlways, S::kSelectionActive, A::kStartSelection},
    {S::kSelectionActive, E::kStitchAccepted, G::kAlways, S::kSelectionActive, A::kStoreStitch},
    {S::kSelectionActive, E::kStitchRejected, G::kAlways, S::kSelectionActive, A::kRetrySelection},
    {S::kSelectionActive, E::kCoagUp, G::kAlways, S::kTeleopIdle, A::kStopAndHold},

    PASSWORD_ROWS(S::kInsertionArmed),
    {S::kInsertionArmed, E::kCoagDown, G::kHasStitch, S::kInsertionActive, A::kStartInsertion},
    {S::kInsertionArmed, E::kCoagDown, G::kAlways, S::kInsertionArmed, A::kRefuseNoStitch},
    {S::kInsertionActive, E::kPhaseComplete, G::kAlways, S::kInsertionActive, A::kNone},
    {S::kInsertionActive, E::kCoagUp, G::kAlways, S::kTeleopIdle, A::kStopAndHold},
    {S::kInsertionActive, E::kGripperRightOpened, G::kAlways, S::kInsertionRegrasp, A::kReleaseForInsertionRegrasp},
    {S::kInsertionRegrasp, E::kGripperRight, G::kAlways, S::kInsertionActive, A::kInsertionRegrasp},
    {S::kInsertionRegrasp, E::kCoagUp, G::kAlways, S::kTeleopIdle, A::kStopAndHold},

    PASSWORD_ROWS(S::kExtractionArmed),
    {S::kExtractionArmed, E::kCoagDown, G::kHasStitch, S::kExtractionActive, A::kStartExtraction},
    {S::kExtractionArmed, E::kCoagDown, G::kAlways, S::kExtractionArmed, A::kRefuseNoStitch},
    {S::kExtractionActive, E::kPhaseComplete, G::kAlways, S::kExtractionActive, A::kNone},
    {S::kExtractionActive, E::kCoagUp, G::kAlways, S::kTeleopIdle, A::kStopAndHold},
    {S::kExtractionActive, E::kGripperLeftOpened, G::kAlways, S::kExtractionRegrasp, A::kReleaseForRegrasp},
    {S::kExtractionRegrasp, E::kGripperLeft, G::kAlways, S::kExtractionActive, A::kRegrasp},
    {S::kExtractionRegrasp, E::kCoagUp, G::kAlways, S::kTeleopIdle, A::kStopAndHold},

    {S::kTeleopIdle, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kTeleopActive, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kSelectionArmed, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kSelectionActive, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kInsertionArmed, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kInsertionActive, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kInsertionRegrasp, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kExtractionArmed, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kExtractionActive, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kExtractionRegrasp, E::kFault, G::kAlways, S::kFault, A::kEnterSafeState},
    {S::kFault, E::kReset, G::kNoActiveFault, S::kTeleopIdle, A::kLeaveSafeState},
};
#undef PASSWORD_ROWS

constexpr int kTransitionCount = static_cast<int>(sizeof kTransitions / sizeof kTransitions[0]);

// The typed buffer with one more closure appended.
void candidate(const PasswordFsm& fsm, char closure, char* out) {
  std::memcpy(out, fsm.typed, static_cast<size_t>(fsm.typed_length));
  out[fsm.typed_length] = closure;
  out[fsm.typed_length + 1] = '\0';
}

bool is_proper_prefix(const char* prefix, const char* word) {
  const size_t n = std::strlen(prefix);
  return n < std::strlen(word) && std::strncmp(prefix, word, n) == 0;
}

bool guard_holds(const PasswordFsm& fsm, FsmGuard guard, FsmEvent event) {
  char typed[kMaxPasswordLength + 2];
  const bool closure = event == E::kGripperRight || event == E::kGripperLeft;
  if (closure) {
    if (fsm.typed_length >= kMaxPasswordLength) typed[0] = '\0';
    else candidate(fsm, event == E::kGripperRight ? 'R' : 'L', typed);
  }
  switch (guard) {
    case G::kAlways: return true;
    case G::kCompletesSelection: return closure && !std::strcmp(typed, fsm.passwords.selection);
    case G::kCompletesInsertion: return closure && !std::strcmp(typed, fsm.passwords.insertion);
    case G::kCompletesExtraction: return closure && !std::strcmp(typed, fsm.passwords.extraction);
    case G::kExtendsAPassword:
      return closure && typed[0] != '\0' &&
             (is_proper_prefix(typed, fsm.passwords.selection) || is_proper_prefix(typed, fsm.passwords.insertion) ||
              is_proper_prefix(typed, fsm.passwords.extraction));
    case G::kHasStitch: return fsm.has_stitch;
    case G::kNoActiveFault: return !fsm.fault_active;
    case G::kCount: break;
  }
  return false;
}

}  // namespace

bool validate_passwords(const PasswordSet& p, char* why, int size) {
  const char* names[] = {"selection", "insertion", "extraction"};
  const char* words[] = {p.selection, p.insertion, p.extraction};
  for (int i = 0; i < 3; ++i) {
    const size_t n = std::strlen(words[i]);
    if (n == 0) return std::snprintf(why, size, "%s password is empty", names[i]), false;
    for (size_t k = 0; k < n; ++k) {
      if (words[i][k] != 'R' && words[i][k] != 'L') {
        return std::snprintf(why, size, "%s password '%s': character %zu is '%c', expected R or L", names[i],
                             words[i], k + 1, words[i][k]),
               false;
      }
    }
  }
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (i == j) continue;
      if (!std::strcmp(words[i], words[j]) || is_proper_prefix(words[i], words[j])) {
        return std::snprintf(why, size, "%s password '%s' is a prefix of %s password '%s'", names[i], words[i],
                             names[j], words[j]),
               false;
      }
    }
  }
  return true;
}

FsmAction fsm_step(PasswordFsm& fsm, FsmEvent event) {
  for (int i = 0; i < kTransitionCount; ++i) {
    const FsmTransition& row = kTransitions[i];
    if (row.state != fsm.state || row.event != event || !guard_holds(fsm, row.guard, event)) continue;
    if (row.action == A::kAppendClosure) {
      fsm.typed[fsm.typed_length++] = event == E::kGripperRight ? 'R' : 'L';
      fsm.typed[fsm.typed_length] = '\0';
    } else if (row.action == A::kClearPassword || row.action == A::kRejectPassword ||
               row.action == A::kEnterSafeState) {
      fsm.typed_length = 0;
      fsm.typed[0] = '\0';
    }
    if (row.action == A::kStoreStitch) fsm.has_stitch = true;
    fsm.state = row.next;
    fsm.last_action = row.action;
    fsm.last_row = i;
    return row.action;
  }
  fsm.last_action = A::kNone;
  fsm.last_row = -1;
  return A::kNone;
}

const FsmTransition* fsm_table(int* count) {
  *count = kTransitionCount;
  return kTransitions;
}

const char* fsm_state_name(FsmState s) {
  static const char* const names[] = {"teleop_idle",       "teleop_active",   "selection_armed",
                                      "selection_active",  "insertion_armed", "insertion_active",
                                      "extraction_armed",  "extraction_active", "fault",
                                      "extraction_regrasp", "insertion_regrasp"};
  return s < S::kCount ? names[static_cast<int>(s)] : "?";
}

const char* fsm_event_name(FsmEvent e) {
  static const char* const names[] = {"coag_down",      "coag_up",         "gripper_R",       "gripper_L",
                                      "password_timeout", "stitch_accepted", "stitch_rejected", "phase_complete",
                                      "fault",          "reset",           "gripper_L_open",  "gripper_R_open"};
  return e < E::kCount ? names[static_cast<int>(e)] : "?";
}

const char* fsm_guard_name(FsmGuard g) {
  static const char* const names[] = {"-",           "completes selection password", "completes insertion password",
                                      "completes extraction password", "extends a password", "stitch accepted",
                                      "no active fault"};
  return g < G::kCount ? names[static_cast<int>(g)] : "?";
}

const char* fsm_action_name(FsmAction a) {
  static const char* const names[] = {"-",
                                      "append closure",
                                      "reject password",
                                      "clear password",
                                      "start telemanipulation",
                                      "start stitch selection",
                                      "start needle insertion",
                                      "start needle extraction",
                                      "stop, slaves hold",
                                      "store stitch",
                                      "forget points, select again",
                                      "refuse: no stitch selected",
                                      "enter safe state",
                                      "leave safe state",
                                      "let go, the tissue holds the needle",
                                      "regrasp, re-plan the rest of the extraction",
                                      "let go, the tissue holds the needle (insertion)",
                                      "regrasp, re-plan the rest of the insertion"};
  return a < A::kCount ? names[static_cast<int>(a)] : "?";
}

const char* fsm_instruction(FsmState s) {
  switch (s) {
    case S::kTeleopIdle: return "Press coag to telemanipulate, or type a gripper password";
    case S::kTeleopActive: return "Telemanipulation: release coag to stop";
    case S::kSelectionArmed: return "Stitch selection armed: press coag";
    case S::kSelectionActive: return "Touch the insertion point, then the extraction point";
    case S::kInsertionArmed: return "Needle insertion armed: press coag";
    case S::kInsertionActive: return "Needle insertion: follow the assistance, release coag to stop";
    case S::kExtractionArmed: return "Needle extraction armed: press coag";
    case S::kExtractionActive: return "Needle extraction: follow the assistance, release coag to stop";
    case S::kFault: return "Fault: robot in safe state; clear the fault and reset";
    case S::kExtractionRegrasp: return "Regrasp: move PSM2 back along the needle and close the left gripper on it";
    case S::kInsertionRegrasp: return "Regrasp: move PSM1 back along the needle and close the right gripper on it";
    case S::kCount: break;
  }
  return "";
}

void print_fsm_table_markdown(std::FILE* out) {
  std::fprintf(out, "| # | state | event | guard | next state | action |\n|---|---|---|---|---|---|\n");
  for (int i = 0; i < kTransitionCount; ++i) {
    const FsmTransition& r = kTransitions[i];
    std::fprintf(out, "| %d | %s | %s | %s | %s | %s |\n", i, fsm_state_name(r.state), fsm_event_name(r.event),
                 fsm_guard_name(r.guard), fsm_state_name(r.next), fsm_action_name(r.action));
  }
}

}  // namespace suture
