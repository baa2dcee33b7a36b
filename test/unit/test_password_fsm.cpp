// The password state machine: sequences an operator would type, checked against Fig. 5's
// behaviour, plus every row of the table reached and the docs equal to the printed table.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "core/fsm/password_fsm.h"

using namespace suture;
using S = FsmState;
using E = FsmEvent;
using A = FsmAction;

namespace {

PasswordFsm fsm_in(S state, const char* typed = "", bool stitch = false, bool fault = false) {
  PasswordFsm f;
  f.state = state;
  std::snprintf(f.typed, sizeof f.typed, "%s", typed);
  f.typed_length = static_cast<int>(std::string(typed).size());
  f.has_stitch = stitch;
  f.fault_active = fault;
  return f;
}

void type(PasswordFsm& f, const char* closures) {
  for (const char* c = closures; *c; ++c) fsm_step(f, *c == 'R' ? E::kGripperRight : E::kGripperLeft);
}

}  // namespace

TEST(PasswordFsm, DefaultPasswordsArmTheirModes) {
  PasswordFsm f;
  type(f, "RL");
  EXPECT_EQ(f.state, S::kSelectionArmed);
  EXPECT_EQ(f.typed_length, 0);
  PasswordFsm g;
  type(g, "RR");
  EXPECT_EQ(g.state, S::kInsertionArmed);
  PasswordFsm h;
  type(h, "LL");
  EXPECT_EQ(h.state, S::kExtractionArmed);
}

TEST(PasswordFsm, CoagRunsTheArmedModeAndReleasingReturnsToTelemanipulation) {
  PasswordFsm f;
  type(f, "RL");
  EXPECT_EQ(fsm_step(f, E::kCoagDown), A::kStartSelection);
  EXPECT_EQ(f.state, S::kSelectionActive);
  EXPECT_EQ(fsm_step(f, E::kStitchAccepted), A::kStoreStitch);
  EXPECT_TRUE(f.has_stitch);
  EXPECT_EQ(fsm_step(f, E::kCoagUp), A::kStopAndHold);
  EXPECT_EQ(f.state, S::kTeleopIdle);
  type(f, "RR");
  EXPECT_EQ(fsm_step(f, E::kCoagDown), A::kStartInsertion);
  EXPECT_EQ(fsm_step(f, E::kPhaseComplete), A::kNone);
  EXPECT_EQ(f.state, S::kInsertionActive);
  EXPECT_EQ(fsm_step(f, E::kCoagUp), A::kStopAndHold);
  type(f, "LL");
  EXPECT_EQ(fsm_step(f, E::kCoagDown), A::kStartExtraction);
  EXPECT_EQ(fsm_step(f, E::kCoagUp), A::kStopAndHold);
  EXPECT_EQ(f.state, S::kTeleopIdle);
  EXPECT_EQ(fsm_step(f, E::kCoagDown), A::kStartTeleoperation);
  EXPECT_EQ(f.state, S::kTeleopActive);
}

TEST(PasswordFsm, UnknownOrMistypedPasswordsAreRejectedAndCleared) {
  PasswordFsm f;
  EXPECT_EQ(fsm_step(f, E::kGripperLeft), A::kAppendClosure);  // "L" is a prefix of "LL"
  EXPECT_EQ(fsm_step(f, E::kGripperRight), A::kRejectPassword);  // "LR" is nothing
  EXPECT_EQ(f.state, S::kTeleopIdle);
  EXPECT_EQ(f.typed_length, 0);
  type(f, "RR");  // the buffer was cleared, so this is a clean insertion password
  EXPECT_EQ(f.state, S::kInsertionArmed);
}

TEST(PasswordFsm, TimeoutClearsAPartialPassword) {
  PasswordFsm f;
  fsm_step(f, E::kGripperRight);
  EXPECT_EQ(f.typed_length, 1);
  EXPECT_EQ(fsm_step(f, E::kPasswordTimeout), A::kClearPassword);
  EXPECT_EQ(f.typed_length, 0);
  fsm_step(f, E::kGripperLeft);
  fsm_step(f, E::kGripperLeft);
  EXPECT_EQ(f.state, S::kExtractionArmed);  // not "RLL"
}

TEST(PasswordFsm, ClosuresWhileAModeRunsAreNotPasswords) {
  for (S active : {S::kTeleopActive, S::kSelectionActive, S::kInsertionActive, S::kExtractionActive}) {
    PasswordFsm f = fsm_in(active, "", true);
    EXPECT_EQ(fsm_step(f, E::kGripperRight), A::kNone);
    EXPECT_EQ(fsm_step(f, E::kGripperLeft), A::kNone);
    EXPECT_EQ(f.state, active);
    EXPECT_EQ(f.typed_length, 0);
    EXPECT_EQ(f.last_row, -1);
  }
}

TEST(PasswordFsm, InsertionWithoutAStitchIsRefused) {
  PasswordFsm f;
  type(f, "RR");
  EXPECT_EQ(fsm_step(f, E::kCoagDown), A::kRefuseNoStitch);
  EXPECT_EQ(f.state, S::kInsertionArmed);
}

TEST(PasswordFsm, ARejectedStitchStaysInSelection) {
  PasswordFsm f = fsm_in(S::kSelectionActive);
  EXPECT_EQ(fsm_step(f, E::kStitchRejected), A::kRetrySelection);
  EXPECT_EQ(f.state, S::kSelectionActive);
  EXPECT_FALSE(f.has_stitch);
}

TEST(PasswordFsm, AFaultInEveryStateEntersTheSafeStateAndResetNeedsItCleared) {
  for (int s = 0; s < static_cast<int>(S::kFault); ++s) {
    PasswordFsm f = fsm_in(static_cast<S>(s), "R", true);
    EXPECT_EQ(fsm_step(f, E::kFault), A::kEnterSafeState) << fsm_state_name(static_cast<S>(s));
    EXPECT_EQ(f.state, S::kFault);
    EXPECT_EQ(f.typed_length, 0);
    f.fault_active = true;
    EXPECT_EQ(fsm_step(f, E::kReset), A::kNone);
    EXPECT_EQ(fsm_step(f, E::kCoagDown), A::kNone);
    EXPECT_EQ(fsm_step(f, E::kGripperRight), A::kNone);
    EXPECT_EQ(f.state, S::kFault);
    f.fault_active = false;
    EXPECT_EQ(fsm_step(f, E::kReset), A::kLeaveSafeState);
    EXPECT_EQ(f.state, S::kTeleopIdle);
  }
}

TEST(PasswordFsm, ConfiguredPasswordsReplaceTheDefaults) {
  PasswordFsm f;
  std::snprintf(f.passwords.selection, sizeof f.passwords.selection, "LRL");
  std::snprintf(f.passwords.insertion, sizeof f.passwords.insertion, "RRR");
  std::snprintf(f.passwords.extraction, sizeof f.passwords.extraction, "LLR");
  type(f, "RL");
  EXPECT_EQ(f.state, S::kTeleopIdle);  // "RL" rejected at L
  type(f, "LRL");
  EXPECT_EQ(f.state, S::kSelectionArmed);
  type(f, "LLR");  // re-arm from an armed state
  EXPECT_EQ(f.state, S::kExtractionArmed);
}

TEST(PasswordFsm, PasswordSetsMustBePrefixFreeAndOfRAndL) {
  char why[160];
  PasswordSet ok;
  EXPECT_TRUE(validate_passwords(ok, why, sizeof why));
  PasswordSet prefix;
  std::snprintf(prefix.insertion, sizeof prefix.insertion, "R");
  EXPECT_FALSE(validate_passwords(prefix, why, sizeof why));
  EXPECT_STREQ(why, "insertion password 'R' is a prefix of selection password 'RL'");
  PasswordSet bad;
  std::snprintf(bad.extraction, sizeof bad.extraction, "LX");
  EXPECT_FALSE(validate_passwords(bad, why, sizeof why));
  EXPECT_STREQ(why, "extraction password 'LX': character 2 is 'X', expected R or L");
  PasswordSet same;
  std::snprintf(same.extraction, sizeof same.extraction, "RR");
  EXPECT_FALSE(validate_passwords(same, why, sizeof why));
}

// Every row can be taken: for each, some set-up (password set, typed prefix, stitch, fault flag)
// makes fsm_step pick exactly that row, and the result is the row's next state and action.
// Three password sets, so that each password ends once with R and once with L.
TEST(PasswordFsm, EveryRowOfTheTableIsReachable) {
  int count = 0;
  const FsmTransition* table = fsm_table(&count);
  const char* prefixes[] = {"", "R", "L"};
  const char* sets[][3] = {{"RL", "RR", "LL"}, {"R", "LR", "LL"}, {"L", "RL", "RR"}};
  for (int i = 0; i < count; ++i) {
    bool reached = false;
    for (const auto& set : sets) {
    for (const char* prefix : prefixes) {
      for (int stitch = 0; stitch < 2 && !reached; ++stitch) {
        for (int fault = 0; fault < 2 && !reached; ++fault) {
          PasswordFsm f = fsm_in(table[i].state, prefix, stitch, fault);
          std::snprintf(f.passwords.selection, sizeof f.passwords.selection, "%s", set[0]);
          std::snprintf(f.passwords.insertion, sizeof f.passwords.insertion, "%s", set[1]);
          std::snprintf(f.passwords.extraction, sizeof f.passwords.extraction, "%s", set[2]);
          const FsmAction action = fsm_step(f, table[i].event);
          if (f.last_row != i) continue;
          reached = true;
          EXPECT_EQ(f.state, table[i].next) << "row " << i;
          EXPECT_EQ(action, table[i].action) << "row " << i;
        }
      }
    }
    }
    EXPECT_TRUE(reached) << "row " << i << " can never be taken";
  }
}

TEST(PasswordFsm, EveryStateHasAnInstruction) {
  for (int s = 0; s < static_cast<int>(S::kCount); ++s) {
    EXPECT_GT(std::string(fsm_instruction(static_cast<S>(s))).size(), 10u);
  }
}

TEST(PasswordFsm, DocsHoldThePrintedTable) {
  char* buffer = nullptr;
  size_t size = 0;
  std::FILE* mem = open_memstream(&buffer, &size);
  print_fsm_table_markdown(mem);
  std::fclose(mem);
  const std::string table(buffer, size);
  std::free(buffer);
  std::ifstream doc(SUTURE_SOURCE_DIR "/docs/state_machine.md");
  std::stringstream text;
  text << doc.rdbuf();
  const std::string s = text.str();
  const std::string begin = "<!-- table:begin -->\n", end = "<!-- table:end -->";
  const size_t b = s.find(begin), e = s.find(end);
  ASSERT_NE(b, std::string::npos);
  ASSERT_NE(e, std::string::npos);
  EXPECT_EQ(s.substr(b + begin.size(), e - b - begin.size()), table)
      << "regenerate with: build/bin/suture fsm --table";
}

// The regrasp rows, each checked against the table itself: the row fsm_step takes for
// (state, event) is the table's row for that pair, with its next state and action.
namespace {

int table_row(S state, E event) {
  int count = 0;
  const FsmTransition* table = fsm_table(&count);
  for (int i = 0; i < count; ++i) {
    if (table[i].state == state && table[i].event == event && table[i].guard == FsmGuard::kAlways) return i;
  }
  return -1;
}

}  // namespace

TEST(PasswordFsm, RegraspLetsGoOnTheLeftOpeningAndResumesOnTheNextLeftClosure) {
  int count = 0;
  const FsmTransition* table = fsm_table(&count);
  struct Step {
    E event;
    S from, to;
    FsmAction action;
  };
  // A surgeon's extraction with two regrasps, then the pedal released.
  const Step script[] = {
      {E::kGripperLeftOpened, S::kExtractionActive, S::kExtractionRegrasp, FsmAction::kReleaseForRegrasp},
      {E::kGripperLeft, S::kExtractionRegrasp, S::kExtractionActive, FsmAction::kRegrasp},
      {E::kGripperLeftOpened, S::kExtractionActive, S::kExtractionRegrasp, FsmAction::kReleaseForRegrasp},
      {E::kGripperLeft, S::kExtractionRegrasp, S::kExtractionActive, FsmAction::kRegrasp},
      {E::kCoagUp, S::kExtractionActive, S::kTeleopIdle, FsmAction::kStopAndHold},
  };
  PasswordFsm f = fsm_in(S::kExtractionActive, "", true);
  for (const Step& step : script) {
    ASSERT_EQ(f.state, step.from);
    const int row = table_row(step.from, step.event);
    ASSERT_GE(row, 0) << fsm_state_name(step.from) << " + " << fsm_event_name(step.event) << " has no row";
    EXPECT_EQ(table[row].next, step.to);
    EXPECT_EQ(table[row].action, step.action);
    EXPECT_EQ(fsm_step(f, step.event), step.action);
    EXPECT_EQ(f.last_row, row);
    EXPECT_EQ(f.state, step.to);
  }
}

TEST(PasswordFsm, RegraspStateLeavesOnCoagUpAndOnAFaultAndIgnoresTheRest) {
  PasswordFsm up = fsm_in(S::kExtractionRegrasp, "", true);
  EXPECT_EQ(fsm_step(up, E::kCoagUp), FsmAction::kStopAndHold);
  EXPECT_EQ(up.state, S::kTeleopIdle);
  PasswordFsm fault = fsm_in(S::kExtractionRegrasp, "", true, true);
  EXPECT_EQ(fsm_step(fault, E::kFault), FsmAction::kEnterSafeState);
  EXPECT_EQ(fault.state, S::kFault);
  // No password is typed and the phase does not complete while no jaw holds the needle.
  for (E e : {E::kGripperRight, E::kGripperLeftOpened, E::kPasswordTimeout, E::kPhaseComplete, E::kCoagDown}) {
    PasswordFsm f = fsm_in(S::kExtractionRegrasp, "", true);
    EXPECT_EQ(fsm_step(f, e), FsmAction::kNone) << fsm_event_name(e);
    EXPECT_EQ(f.state, S::kExtractionRegrasp);
    EXPECT_EQ(f.last_row, -1);
  }
  // The opening means nothing outside extraction (it is the first half of a closure there).
  for (S s : {S::kTeleopIdle, S::kTeleopActive, S::kInsertionActive, S::kExtractionArmed}) {
    PasswordFsm f = fsm_in(s, "", true);
    EXPECT_EQ(fsm_step(f, E::kGripperLeftOpened), FsmAction::kNone) << fsm_state_name(s);
    EXPECT_EQ(f.state, s);
  }
}

// The insertion's regrasp, the same step on the right gripper: an insertion with two regrasps
// (the right opening lets PSM1 go, the next right closure takes the needle again), the
// phase's completion only in insertion_active, then the pedal released; every step is the
// table's row for (state, event).
TEST(PasswordFsm, InsertionRegraspLetsGoOnTheRightOpeningAndResumesOnTheNextRightClosure) {
  int count = 0;
  const FsmTransition* table = fsm_table(&count);
  struct Step {
    E event;
    S from, to;
    FsmAction action;
  };
  const Step script[] = {
      {E::kGripperRightOpened, S::kInsertionActive, S::kInsertionRegrasp, FsmAction::kReleaseForInsertionRegrasp},
      {E::kGripperRight, S::kInsertionRegrasp, S::kInsertionActive, FsmAction::kInsertionRegrasp},
      {E::kGripperRightOpened, S::kInsertionActive, S::kInsertionRegrasp, FsmAction::kReleaseForInsertionRegrasp},
      {E::kGripperRight, S::kInsertionRegrasp, S::kInsertionActive, FsmAction::kInsertionRegrasp},
      {E::kPhaseComplete, S::kInsertionActive, S::kInsertionActive, FsmAction::kNone},
      {E::kCoagUp, S::kInsertionActive, S::kTeleopIdle, FsmAction::kStopAndHold},
  };
  PasswordFsm f = fsm_in(S::kInsertionActive, "", true);
  for (const Step& step : script) {
    ASSERT_EQ(f.state, step.from);
    const int row = table_row(step.from, step.event);
    ASSERT_GE(row, 0) << fsm_state_name(step.from) << " + " << fsm_event_name(step.event) << " has no row";
    EXPECT_EQ(table[row].next, step.to);
    EXPECT_EQ(table[row].action, step.action);
    EXPECT_EQ(fsm_step(f, step.event), step.action);
    EXPECT_EQ(f.last_row, row);
    EXPECT_EQ(f.state, step.to);
  }
}

TEST(PasswordFsm, InsertionRegraspStateLeavesOnCoagUpAndOnAFaultAndIgnoresTheRest) {
  PasswordFsm up = fsm_in(S::kInsertionRegrasp, "", true);
  EXPECT_EQ(fsm_step(up, E::kCoagUp), FsmAction::kStopAndHold);
  EXPECT_EQ(up.state, S::kTeleopIdle);
  PasswordFsm fault = fsm_in(S::kInsertionRegrasp, "", true, true);
  EXPECT_EQ(fsm_step(fault, E::kFault), FsmAction::kEnterSafeState);
  EXPECT_EQ(fault.state, S::kFault);
  // No password, no completion and no left-hand step while PSM1 holds no needle.
  for (E e : {E::kGripperLeft, E::kGripperLeftOpened, E::kGripperRightOpened, E::kPasswordTimeout, E::kPhaseComplete,
              E::kCoagDown}) {
    PasswordFsm f = fsm_in(S::kInsertionRegrasp, "", true);
    EXPECT_EQ(fsm_step(f, e), FsmAction::kNone) << fsm_event_name(e);
    EXPECT_EQ(f.state, S::kInsertionRegrasp);
    EXPECT_EQ(f.last_row, -1);
  }
  // The right opening means nothing outside insertion, nor a right closure inside it (the grip).
  for (S s : {S::kTeleopIdle, S::kTeleopActive, S::kInsertionArmed, S::kExtractionActive, S::kExtractionRegrasp}) {
    PasswordFsm f = fsm_in(s, "", true);
    EXPECT_EQ(fsm_step(f, E::kGripperRightOpened), FsmAction::kNone) << fsm_state_name(s);
    EXPECT_EQ(f.state, s);
  }
  PasswordFsm grip = fsm_in(S::kInsertionActive, "", true);
  EXPECT_EQ(fsm_step(grip, E::kGripperRight), FsmAction::kNone);
  EXPECT_EQ(grip.state, S::kInsertionActive);
}
