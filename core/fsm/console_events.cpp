#include "core/fsm/console_events.h"

namespace suture {
namespace {

void push(ConsoleEvents& out, FsmEvent e) {
  if (out.count < kMaxEventsPerTick) out.event[out.count++] = e;
}

// Hysteresis: closed below the lower threshold, open above the upper; returns true on closing,
// and sets *opened on opening.
bool closes(bool& closed, double angle, const ConsoleEventSettings& s, bool* opened = nullptr) {
  if (!closed && angle < s.gripper_closed_rad) {
    closed = true;
    return true;
  }
  if (closed && angle > s.gripper_open_rad) {
    closed = false;
    if (opened) *opened = true;
  }
  return false;
}

}  // namespace

ConsoleEvents detect_console_events(ConsoleEventDetector& d, const ConsoleSample& s, bool partial_password) {
  ConsoleEvents out;
  if (!d.started) {
    // The first sample sets the reference: a pedal already down or a gripper already closed at
    // start-up is not an event.
    d.started = true;
    d.coag = s.coag;
    d.camera = s.camera;
    d.reset = s.reset;
    d.right_closed = s.gripper_right < d.settings.gripper_closed_rad;
    d.left_closed = s.gripper_left < d.settings.gripper_closed_rad;
    d.last_closure_ns = s.time_ns;
    return out;
  }
  if (s.coag != d.coag) push(out, s.coag ? FsmEvent::kCoagDown : FsmEvent::kCoagUp);
  d.coag = s.coag;
  out.camera_pressed = s.camera && !d.camera;
  d.camera = s.camera;
  if (s.reset && !d.reset) push(out, FsmEvent::kReset);
  d.reset = s.reset;
  bool right_opened = false;
  if (closes(d.right_closed, s.gripper_right, d.settings, &right_opened)) {
    push(out, FsmEvent::kGripperRight);
    d.last_closure_ns = s.time_ns;
  }
  bool left_opened = false;
  if (closes(d.left_closed, s.gripper_left, d.settings, &left_opened)) {
    push(out, FsmEvent::kGripperLeft);
    d.last_closure_ns = s.time_ns;
  }
  if (right_opened && d.report_right_opening) push(out, FsmEvent::kGripperRightOpened);
  if (left_opened && d.report_left_opening) push(out, FsmEvent::kGripperLeftOpened);
  if (partial_password && s.time_ns - d.last_closure_ns > static_cast<int64_t>(d.settings.password_timeout_s * 1e9)) {
    push(out, FsmEvent::kPasswordTimeout);
    d.last_closure_ns = s.time_ns;
  }
  return out;
}

}  // namespace suture
