#include "msgs/assist_telemetry.h"

#include <chrono>
#include <cstdio>
#include <cstring>

namespace suture::msgs {
namespace {

bool same_metrics(const PhaseMetrics& a, const PhaseMetrics& b) {
  return a.time_s == b.time_s && a.fnt_mean_N == b.fnt_mean_N && a.fnt_max_N == b.fnt_max_N &&
         a.path_rms_m == b.path_rms_m && a.path_max_m == b.path_max_m && a.samples == b.samples &&
         a.success == b.success;
}

// "axis fault, non-finite" for AssistFault bits (static text, no allocation); a collision names
// its pair and distance instead, the bits are in the code.
void assist_fault_text(uint32_t bits, bool fsm_fault, const CollisionFinding* collision,
                       const PlausibilityFinding* plausibility, char* out, size_t size) {
  if ((bits & kAssistFaultImplausible) && plausibility && plausibility->quantity != PlausibilityQuantity::kNone) {
    char why[128];
    describe_plausibility(*plausibility, why, sizeof why);
    if (std::snprintf(out, size, "implausible %s: safe state", why) < 0) out[0] = '\0';
    return;
  }
  if ((bits & kAssistFaultCollision) && collision && collision->outcome != CollisionOutcome::kClear) {
    const bool refused = collision->outcome == CollisionOutcome::kRefused;
    // Cut at `size` (fault_t's text): the pair's name comes first.
    if (std::snprintf(out, size, "collision %s %.2f mm (%s %.2f): %s", collision->pair, collision->distance_m * 1e3,
                      refused ? "hard limit" : "margin", collision->threshold_m * 1e3,
                      refused ? "safe state" : "scaled") < 0) {
      out[0] = '\0';
    }
    return;
  }
  if (bits == 0) {
    std::snprintf(out, size, "assist %s", fsm_fault ? "in its fault state, no fault active now: reset with bicoag"
                                                      : "left its fault state");
    return;
  }
  // Cut at `size` when every bit is set (the bits are in the code).
  if (std::snprintf(out, size, "assist fault:%s%s%s%s%s%s%s", bits & kAssistFaultAxis ? " axis fault" : "",
                bits & kAssistFaultNonFinite ? " non-finite value" : "", bits & kAssistFaultArmMissing ? " arm missing" : "",
                bits & kAssistFaultHal ? " HAL fault" : "",
                bits & kAssistFaultCommandRefused ? " command refused" : "",
                bits & kAssistFaultCollision ? " collision" : "", bits & kAssistFaultImplausible ? " implausible" : "") < 0) {
    out[0] = '\0';
  }
}

}  // namespace

bool AssistTelemetry::open(Bus& bus, const AssistTelemetrySettings& settings, std::string* error) {
  stop_worker();
  settings_ = settings;
  if (settings_.decimation == 0) settings_.decimation = 1;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!settings_.arms[a]) continue;
    if (settings_.state_messages) {
      const bool ok = a < 2 ? master_state_[a].open(bus, channel::state(a), error)
                            : slave_state_[a - 2].open(bus, channel::state(a), error);
      if (!ok) return false;
    }
    if (!cp_[a].open(bus, channel::measured_cp(a), error) || !cf_[a].open(bus, channel::measured_cf(a), error)) return false;
  }
  if (!assist_.open(bus, error, settings_.faults_channel)) return false;
  if (settings_.deferred) ring_.reset(settings_.queue_depth);
  ticks_ = snapshots_ = faults_raised_ = 0;
  stitch_count_ = 0;
  had_stitch_ = false;
  last_metrics_[0] = last_metrics_[1] = PhaseMetrics{};
  last_assist_faults_ = last_loop_faults_ = last_hal_faults_ = 0;
  last_fsm_fault_ = false;
  return true;
}

AssistTelemetry::Snapshot* AssistTelemetry::begin() {
  Snapshot* s = settings_.deferred ? ring_.acquire() : &inline_slot_;
  if (s) {
    s->parts = 0;
    s->fault_count = 0;
  }
  return s;
}

void AssistTelemetry::commit() {
  ++snapshots_;
  if (settings_.deferred) {
    ring_.commit();
  } else {
    publish(inline_slot_);
  }
}

void AssistTelemetry::add_fault(Snapshot& s, uint8_t source, int32_t code, int8_t arm, bool active, const char* text) {
  if (s.fault_count >= kMaxFaults) return;
  FaultSlot& f = s.faults[s.fault_count++];
  f.code = code;
  f.source = source;
  f.arm = arm;
  f.active = active;
  std::snprintf(f.text, sizeof f.text, "%s", text ? text : "");
  ++faults_raised_;
}

void AssistTelemetry::raise_fault(uint8_t source, int32_t code, int8_t arm, bool active, const char* text) {
  Snapshot* s = begin();
  if (!s) return;
  add_fault(*s, source, code, arm, active, text);
  commit();
}

void AssistTelemetry::fill_arms(Snapshot& s, const ArmSet& arms, const ArmReading* reading, const hal_input_frame& in) {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!settings_.arms[a] || !reading[a].valid) continue;
    s.parts |= 1u << a;
    if (settings_.state_messages && a < 2) fill_master_state(a, reading[a], in.arm[a], in.console, in.timestamp_ns, &s.master[a]);
    fill_measured_cp(a, arms.base_in_world[a], reading[a].tip, in.timestamp_ns, &s.cp[a]);
    // MTMs: the operator's wrench (minus the observer's external wrench); PSMs: filled by the caller.
    fill_measured_cf(a, arms.base_in_world[a], -reading[a].wrench, in.timestamp_ns, &s.cf[a]);
  }
}

void AssistTelemetry::watch_faults(Snapshot* s, uint32_t assist_faults, bool fsm_fault, uint32_t loop_faults,
                                   uint32_t hal_faults, bool* any, const CollisionFinding* collision,
                                   const PlausibilityFinding* plausibility) {
  char text[97];
  if (assist_faults != last_assist_faults_ || fsm_fault != last_fsm_fault_) {
    assist_fault_text(assist_faults, fsm_fault, collision, plausibility, text, sizeof text);
    if (s) add_fault(*s, SUTURE_MSGS_FAULT_T_SOURCE_ASSIST, static_cast<int32_t>(assist_faults), -1, fsm_fault, text);
    last_assist_faults_ = assist_faults;
    last_fsm_fault_ = fsm_fault;
    *any = true;
  }
  if (loop_faults != last_loop_faults_) {
    std::snprintf(text, sizeof text, "control loop faults 0x%x%s%s%s", loop_faults,
                  loop_faults & static_cast<uint32_t>(LoopFault::kOverruns) ? " overruns" : "",
                  loop_faults & static_cast<uint32_t>(LoopFault::kReadFailed) ? " read failed" : "",
                  loop_faults & static_cast<uint32_t>(LoopFault::kWriteFailed) ? " write failed" : "");
    if (s) add_fault(*s, SUTURE_MSGS_FAULT_T_SOURCE_LOOP, static_cast<int32_t>(loop_faults), -1, loop_faults != 0, text);
    last_loop_faults_ = loop_faults;
    *any = true;
  }
  if (hal_faults != last_hal_faults_) {
    std::snprintf(text, sizeof text, "HAL faults 0x%x", hal_faults);
    if (s) add_fault(*s, SUTURE_MSGS_FAULT_T_SOURCE_HAL, static_cast<int32_t>(hal_faults), -1, hal_faults != 0, text);
    last_hal_faults_ = hal_faults;
    *any = true;
  }
}

void AssistTelemetry::on_arms_tick(const ArmSet& arms, const ArmReading* reading, const hal_input_frame& in,
                                   uint32_t loop_faults, uint32_t hal_faults) {
  const bool due = ticks_++ % settings_.decimation == 0;
  const bool changed = loop_faults != last_loop_faults_ || hal_faults != last_hal_faults_;
  if (!due && !changed) return;
  Snapshot* s = begin();
  bool any = false;
  watch_faults(s, last_assist_faults_, last_fsm_fault_, loop_faults, hal_faults, &any);
  if (!s) return;
  if (due) fill_arms(*s, arms, reading, in);
  commit();
}

void AssistTelemetry::on_assist_tick(const AssistController& c, const hal_input_frame& in, uint32_t loop_faults,
                                     uint32_t hal_faults) {
  const bool due = ticks_++ % settings_.decimation == 0;
  const bool fsm_fault = c.fsm.state == FsmState::kFault;
  const bool new_stitch = settings_.assist && c.status.has_stitch &&
                          (!had_stitch_ || c.stitch.insertion_point != last_insertion_point_ ||
                           c.stitch.extraction_point != last_extraction_point_);
  bool new_metrics[2];
  for (int p = 0; p < 2; ++p) {
    new_metrics[p] = settings_.assist && c.status.metrics[p].samples > 0 && !same_metrics(c.status.metrics[p], last_metrics_[p]);
  }
  const bool faults_changed = c.status.faults != last_assist_faults_ || fsm_fault != last_fsm_fault_ ||
                              loop_faults != last_loop_faults_ || hal_faults != last_hal_faults_;
  if (!due && !new_stitch && !new_metrics[0] && !new_metrics[1] && !faults_changed) return;
  Snapshot* s = begin();
  bool any = false;
  watch_faults(s, c.status.faults, fsm_fault, loop_faults, hal_faults, &any, &c.status.collision, &c.status.plausibility);
  // Events are remembered as published even when the ring was full: the drop is counted, and
  // publishing the same event again later would report a change that did not happen.
  if (new_stitch) {
    had_stitch_ = true;
    last_insertion_point_ = c.stitch.insertion_point;
    last_extraction_point_ = c.stitch.extraction_point;
  }
  for (int p = 0; p < 2; ++p) {
    if (new_metrics[p]) last_metrics_[p] = c.status.metrics[p];
  }
  if (!s) return;
  if (due) {
    fill_arms(*s, *c.arms, c.reading, in);
    for (int pair = 0; pair < kPairCount; ++pair) {
      const int a = HAL_ARM_PSM1 + pair;
      if (!(s->parts & (1u << a))) continue;
      if (settings_.state_messages) fill_slave_state(c, pair, in, &s->slave[pair]);
      Vec6 force = Vec6::Zero();
      force.head<3>() = c.status.slave_force[pair];
      fill_measured_cf(a, c.arms->base_in_world[a], force, in.timestamp_ns, &s->cf[a]);
    }
    if (settings_.assist) {
      s->parts |= kStatus;
      s->status = assist_status_report(c, loop_faults, hal_faults);
    }
  }
  if (new_stitch) {
    s->parts |= kStitch;
    StitchReport& r = s->stitch;
    r.index = stitch_count_++;
    r.insertion_point = c.stitch.insertion_point;
    r.extraction_point = c.stitch.extraction_point;
    r.frame = c.plan[0].frame;
    r.radius = c.plan[0].path.radius;
    r.base_angle = c.plan[0].path.base_angle;
    r.insertion_angle = c.plan[0].path.insertion_angle;
    r.extraction_angle = c.plan[0].path.extraction_angle;
  }
  for (int p = 0; p < 2; ++p) {
    if (!new_metrics[p]) continue;
    // One metrics message per slot: a second phase finishing in the same tick waits for the next.
    if (s->parts & kMetrics) {
      last_metrics_[p] = PhaseMetrics{};
      continue;
    }
    s->parts |= kMetrics;
    s->metrics.stitch_index = stitch_count_ > 0 ? stitch_count_ - 1 : 0;
    s->metrics.phase = static_cast<uint8_t>(p);
    s->metrics.paradigm = static_cast<uint8_t>(p == 0 ? c.settings.insertion_paradigm : c.settings.extraction_paradigm);
    s->metrics.metrics = c.status.metrics[p];
  }
  commit();
}

void AssistTelemetry::publish(const Snapshot& s) {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!(s.parts & (1u << a))) continue;
    if (settings_.state_messages) {
      if (a < 2) {
        suture_msgs_master_state_t m = s.master[a];
        master_state_[a].publish(m);
      } else {
        suture_msgs_slave_state_t m = s.slave[a - 2];
        slave_state_[a - 2].publish(m);
      }
    }
    suture_msgs_pose_t cp = s.cp[a];
    cp_[a].publish(cp);
    suture_msgs_wrench_t cf = s.cf[a];
    cf_[a].publish(cf);
  }
  if (s.parts & kStatus) assist_.publish_status(s.status);
  if (s.parts & kStitch) assist_.publish_stitch(s.stitch);
  if (s.parts & kMetrics) assist_.publish_metrics(s.metrics);
  for (int i = 0; i < s.fault_count; ++i) {
    const FaultSlot& f = s.faults[i];
    FaultReport r;
    r.code = f.code;
    r.source = f.source;
    r.arm = f.arm;
    r.active = f.active;
    r.text = f.text;
    assist_.publish_fault(r);
  }
}

int AssistTelemetry::drain(int max) {
  if (!settings_.deferred) return 0;
  int n = 0;
  while (n < max) {
    const Snapshot* s = ring_.peek();
    if (!s) break;
    publish(*s);
    ring_.release();
    ++n;
  }
  return n;
}

bool AssistTelemetry::start_worker(int poll_ms) {
  if (!settings_.deferred) return false;
  return worker_.start([this] { drain(); }, poll_ms);
}

void AssistTelemetry::stop_worker() { worker_.stop(); }

}  // namespace suture::msgs
