// Turns the console and gripper readings of each tick into the state machine's events: pedal
// edges, gripper closures (with hysteresis, so a trembling hand types one closure), the left
// gripper's opening during extraction (a regrasp) and the password timeout.
#pragma once

#include <cstdint>

#include "core/fsm/password_fsm.h"

namespace suture {

struct ConsoleEventSettings {
  double gripper_closed_rad = 0.15;   // below this the gripper counts as closed
  double gripper_open_rad = 0.35;     // above this it counts as open again
  double password_timeout_s = 2.0;    // a partial password is dropped after this long
};

struct ConsoleSample {
  int64_t time_ns = 0;
  bool coag = false;
  bool camera = false;
  bool reset = false;           // the reset pedal (bicoag): a press leaves the fault state
  double gripper_right = 1.0;   // rad
  double gripper_left = 1.0;
};

constexpr int kMaxEventsPerTick = 6;

struct ConsoleEvents {
  FsmEvent event[kMaxEventsPerTick];
  int count = 0;
  bool camera_pressed = false;  // rising edge of the camera pedal (toggles adaptation gamma)
};

struct ConsoleEventDetector {
  ConsoleEventSettings settings;
  bool started = false;
  bool coag = false;
  bool camera = false;
  bool reset = false;
  bool right_closed = false;
  bool left_closed = false;
  // A gripper's opening is an event only where it means something (a regrasp: the right during
  // insertion, the left during extraction, set by the controller each tick): elsewhere an
  // opening is the first half of a closure.
  bool report_left_opening = false;
  bool report_right_opening = false;
  int64_t last_closure_ns = 0;
};

// `partial_password`: the FSM has a partial password typed (the timeout only runs then).
ConsoleEvents detect_console_events(ConsoleEventDetector& d, const ConsoleSample& s, bool partial_password);

}  // namespace suture
