// The content checks of received messages (check_message per type, the reject names and their
// one-line descriptions; docs/lcm.md "Rejected messages").
#include "msgs/lcm_bus.h"

#include <cmath>
#include <cstdlib>
#include <cstring>

#include "core/fsm/password_fsm.h"

namespace suture::msgs {

// ---------------------------------------------------------------- validation

const char* reject_name(Reject reason) {
  switch (reason) {
    case Reject::kFingerprint: return "fingerprint";
    case Reject::kSize: return "size";
    case Reject::kNonFinite: return "non_finite";
    case Reject::kRange: return "range";
    case Reject::kWrongArm: return "wrong_arm";
    case Reject::kOutOfBounds: return "out_of_bounds";
    case Reject::kStale: return "stale";
    case Reject::kFuture: return "future";
    case Reject::kDuplicate: return "duplicate";
    case Reject::kReordered: return "reordered";
    case Reject::kUnauthenticated: return "unauthenticated";
    case Reject::kUnknownKey: return "unknown_key";
    case Reject::kBadMac: return "bad_mac";
    case Reject::kWrongSender: return "wrong_sender";
    case Reject::kExpired: return "expired";
    case Reject::kEarly: return "early";
    case Reject::kReplayed: return "replayed";
    case Reject::kOutOfOrder: return "out_of_order";
    case Reject::kCount: break;
  }
  return "?";
}

int describe_reject(char* out, size_t size, const RejectCause& c) {
  if (c.reason == Reject::kOutOfBounds && !c.bound.ok) {
    char text[160];
    safety::format_violation(text, sizeof text, c.bound);
    return std::snprintf(out, size, "%s: %s", reject_name(c.reason), text);
  }
  return std::snprintf(out, size, "%s: %s", reject_name(c.reason), c.detail ? c.detail : "");
}

int describe_rejects(char* out, size_t size, const char* channel, uint64_t count, const RejectCause& latest) {
  char cause[192];
  describe_reject(cause, sizeof cause, latest);
  return std::snprintf(out, size, "%s: %llu rejected (%s)", channel, static_cast<unsigned long long>(count), cause);
}

namespace {

// Collects the first failure; every check after it is skipped.
class Checker {
 public:
  explicit Checker(const ContentLimits& limits) : limits_(limits) {}

  Checker& finite(const double* v, int n, const char* what) {
    if (!v_.ok) return *this;
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(v[i])) return fail(Reject::kNonFinite, what);
    }
    return *this;
  }
  Checker& finite(double v, const char* what) { return finite(&v, 1, what); }
  Checker& quaternion(const double* q, const char* what) {
    if (!v_.ok) return *this;
    finite(q, 4, what);
    if (!v_.ok) return *this;
    const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(std::fabs(norm - 1.0) <= limits_.quaternion_tolerance)) return fail(Reject::kRange, what);
    return *this;
  }
  Checker& range(int64_t v, int64_t lo, int64_t hi, const char* what) {
    if (v_.ok && (v < lo || v > hi)) fail(Reject::kRange, what);
    return *this;
  }
  Checker& boolean(int8_t v, const char* what) { return range(v, 0, 1, what); }
  Checker& at_least(double v, double lo, const char* what) {
    if (!v_.ok) return *this;
    finite(v, what);
    if (v_.ok && !(v >= lo)) fail(Reject::kRange, what);
    return *this;
  }
  Checker& within(double v, double lo, double hi, const char* what) {
    if (!v_.ok) return *this;
    finite(v, what);
    if (v_.ok && !(v >= lo && v <= hi)) fail(Reject::kRange, what);
    return *this;
  }
  Checker& length(int64_t v, int64_t max, const char* what) {
    if (v_.ok && (v < 0 || v > max)) fail(Reject::kSize, what);
    return *this;
  }
  // A valid arm id in [lo, hi], and the channel's one if the limits name one.
  Checker& arm(int8_t a, int lo, int hi) {
    range(a, lo, hi, "arm id out of range for this type");
    if (v_.ok && limits_.expected_arm >= 0 && a != limits_.expected_arm) fail(Reject::kWrongArm, "arm id is not this channel's arm");
    return *this;
  }
  template <class M>
  Checker& header(const M& m) {
    range(m.sequence, 0, INT64_MAX, "negative sequence");
    range(m.timestamp_ns, 0, INT64_MAX, "negative timestamp");
    return *this;
  }
  Checker& require(bool condition, Reject reason, const char* what) {
    if (v_.ok && !condition) fail(reason, what);
    return *this;
  }
  // After the form checks: the physical bounds, when the subscription names them.
  template <class Check, class Fields>
  Checker& bounded(Check check, const Fields& fields) {
    if (!v_.ok || !limits_.bounds) return *this;
    const safety::BoundViolation b = check(fields, *limits_.bounds);
    if (!b.ok) {
      fail(Reject::kOutOfBounds, b.field);
      v_.bound = b;
    }
    return *this;
  }
  Verdict verdict() const { return v_; }

 private:
  Checker& fail(Reject reason, const char* what) {
    v_.ok = false;
    v_.reason = reason;
    v_.detail = what;
    return *this;
  }
  const ContentLimits& limits_;
  Verdict v_;
};

constexpr int kMasterArmLo = HAL_ARM_MTMR, kMasterArmHi = HAL_ARM_MTML;
constexpr int kSlaveArmLo = HAL_ARM_PSM1, kSlaveArmHi = HAL_ARM_PSM2;
constexpr double kSigmaSlack = 1e-6;  // sigma in [0, 1] up to rounding

}  // namespace

safety::CommandFields bounded_fields(const suture_msgs_master_command_t& m) {
  safety::CommandFields f;
  f.arm = m.arm;
  f.fixture = m.mode == SUTURE_MSGS_MASTER_COMMAND_T_MODE_IMPEDANCE;
  f.reference_position = m.reference_position;
  f.reference_twist = m.reference_twist;
  f.stiffness = m.stiffness;
  f.stiffness_rate = m.stiffness_rate;
  f.alpha_peak = m.alpha_peak;
  f.damping = m.damping;
  return f;
}

safety::MasterStateFields bounded_fields(const suture_msgs_master_state_t& m) {
  safety::MasterStateFields f;
  f.arm = m.arm;
  f.count = m.count;
  f.position = m.position;
  f.velocity = m.velocity;
  f.effort = m.effort;
  f.pose_position = m.pose_position;
  f.twist = m.twist;
  f.gripper = m.gripper;
  f.hand_wrench = m.hand_wrench;
  return f;
}

Verdict check_message(const suture_msgs_joint_state_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).arm(m.arm, 0, HAL_ARM_COUNT - 1).length(m.count, HAL_MAX_AXES, "axis count beyond 8");
  c.finite(m.position, 8, "position not finite").finite(m.velocity, 8, "velocity not finite");
  c.finite(m.effort, 8, "effort not finite");
  return c.verdict();
}

Verdict check_message(const suture_msgs_pose_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).arm(m.arm, 0, HAL_ARM_COUNT - 1).finite(m.position, 3, "position not finite");
  c.quaternion(m.orientation, "orientation is not a unit quaternion");
  return c.verdict();
}

Verdict check_message(const suture_msgs_wrench_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).arm(m.arm, 0, HAL_ARM_COUNT - 1).finite(m.wrench, 6, "wrench not finite");
  return c.verdict();
}

Verdict check_message(const suture_msgs_master_state_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).arm(m.arm, kMasterArmLo, kMasterArmHi).length(m.count, 8, "axis count beyond 8");
  c.finite(m.position, 8, "joint position not finite").finite(m.velocity, 8, "joint velocity not finite");
  c.finite(m.effort, 8, "joint effort not finite");
  for (int i = 0; i < 8; ++i) c.range(m.axis_status[i], 0, 0xFF, "unknown axis status bits");
  c.finite(m.pose_position, 3, "pose position not finite");
  c.quaternion(m.pose_orientation, "pose orientation is not a unit quaternion");
  c.finite(m.twist, 6, "twist not finite").finite(m.gripper, "gripper not finite");
  c.finite(m.hand_wrench, 6, "hand wrench not finite");
  c.boolean(m.coag, "coag not 0/1").boolean(m.clutch, "clutch not 0/1").boolean(m.camera, "camera not 0/1");
  c.boolean(m.camera_minus, "camera_minus not 0/1").boolean(m.camera_plus, "camera_plus not 0/1");
  c.boolean(m.bicoag, "bicoag not 0/1").boolean(m.operator_present, "operator_present not 0/1");
  c.bounded(safety::check_master_state, bounded_fields(m));
  return c.verdict();
}

Verdict check_message(const suture_msgs_slave_state_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).arm(m.arm, kSlaveArmLo, kSlaveArmHi).length(m.count, 7, "axis count beyond 7");
  c.finite(m.position, 7, "joint position not finite").finite(m.velocity, 7, "joint velocity not finite");
  c.finite(m.effort, 7, "joint effort not finite").finite(m.tip_position, 3, "tip position not finite");
  c.quaternion(m.tip_orientation, "tip orientation is not a unit quaternion");
  c.boolean(m.needle_valid, "needle_valid not 0/1").finite(m.needle_position, 3, "needle position not finite");
  c.quaternion(m.needle_orientation, "needle orientation is not a unit quaternion");
  c.finite(m.trocar_force, 2, "trocar force not finite").boolean(m.trocar_valid, "trocar_valid not 0/1");
  c.finite(m.fused_force, 3, "fused force not finite").finite(m.jaw, "jaw not finite");
  return c.verdict();
}

Verdict check_message(const suture_msgs_master_command_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).arm(m.arm, kMasterArmLo, kMasterArmHi);
  c.range(m.mode, SUTURE_MSGS_MASTER_COMMAND_T_MODE_DISABLED, SUTURE_MSGS_MASTER_COMMAND_T_MODE_IMPEDANCE, "unknown mode");
  c.finite(m.reference_position, 3, "reference position not finite");
  c.quaternion(m.reference_orientation, "reference orientation is not a unit quaternion");
  c.finite(m.reference_twist, 6, "reference twist not finite");
  c.at_least(m.stiffness, 0.0, "negative or non-finite stiffness").finite(m.stiffness_rate, "stiffness rate not finite");
  c.at_least(m.alpha_peak, 0.0, "negative or non-finite alpha_peak").at_least(m.damping, 0.0, "negative or non-finite damping");
  c.bounded(safety::check_master_command, bounded_fields(m));
  return c.verdict();
}

Verdict check_message(const suture_msgs_assist_status_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).range(m.fsm_state, 0, static_cast<int>(FsmState::kCount) - 1, "unknown FSM state");
  c.range(m.paradigm, SUTURE_MSGS_ASSIST_STATUS_T_PARADIGM_TELEMANIPULATION, SUTURE_MSGS_ASSIST_STATUS_T_PARADIGM_SHARED_MAPPING,
          "unknown paradigm");
  c.range(m.phase, SUTURE_MSGS_ASSIST_STATUS_T_PHASE_INSERTION, SUTURE_MSGS_ASSIST_STATUS_T_PHASE_EXTRACTION, "unknown phase");
  c.length(m.password_length, kMaxPasswordLength, "password length beyond 6");
  for (int i = 0; i < 6; ++i) {
    const int8_t ch = m.password[i];
    c.require(i < m.password_length ? (ch == 'R' || ch == 'L') : ch == 0, Reject::kRange,
              "password entries must be 'R'/'L', then 0");
  }
  c.within(m.sigma, -kSigmaSlack, 1.0 + kSigmaSlack, "sigma outside [0, 1]");
  c.within(m.sigma_f, -kSigmaSlack, 1.0 + kSigmaSlack, "sigma_f outside [0, 1]");
  c.at_least(m.stiffness, 0.0, "negative or non-finite stiffness").boolean(m.has_stitch, "has_stitch not 0/1");
  c.finite(m.stitch_position, 3, "stitch position not finite");
  c.quaternion(m.stitch_orientation, "stitch orientation is not a unit quaternion");
  c.range(m.instruction_id, 0, INT16_MAX, "negative instruction id");
  return c.verdict();
}

Verdict check_message(const suture_msgs_stitch_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).range(m.stitch_index, 0, INT32_MAX, "negative stitch index");
  c.finite(m.insertion_point, 3, "insertion point not finite").finite(m.extraction_point, 3, "extraction point not finite");
  c.finite(m.frame_position, 3, "frame position not finite");
  c.quaternion(m.frame_orientation, "frame orientation is not a unit quaternion");
  c.finite(m.radius, "radius not finite");
  c.require(m.radius > 0.0, Reject::kRange, "radius not positive");
  c.within(m.base_angle, 0.0, M_PI, "base angle outside [0, pi]");
  c.within(m.insertion_angle, 0.0, 2.0 * M_PI, "insertion angle outside [0, 2 pi]");
  c.within(m.extraction_angle, 0.0, 2.0 * M_PI, "extraction angle outside [0, 2 pi]");
  return c.verdict();
}

Verdict check_message(const suture_msgs_stitch_metrics_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).range(m.stitch_index, 0, INT32_MAX, "negative stitch index");
  c.range(m.phase, SUTURE_MSGS_ASSIST_STATUS_T_PHASE_INSERTION, SUTURE_MSGS_ASSIST_STATUS_T_PHASE_EXTRACTION, "unknown phase");
  c.range(m.paradigm, SUTURE_MSGS_ASSIST_STATUS_T_PARADIGM_TELEMANIPULATION, SUTURE_MSGS_ASSIST_STATUS_T_PARADIGM_SHARED_MAPPING,
          "unknown paradigm");
  c.at_least(m.time_s, 0.0, "negative or non-finite time");
  c.at_least(m.fnt_mean, 0.0, "negative or non-finite mean force").at_least(m.fnt_max, 0.0, "negative or non-finite max force");
  c.at_least(m.path_rms, 0.0, "negative or non-finite path rms").at_least(m.path_max, 0.0, "negative or non-finite path max");
  c.range(m.samples, 0, INT32_MAX, "negative sample count").boolean(m.success, "success not 0/1");
  return c.verdict();
}

Verdict check_message(const suture_msgs_loop_stats_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).finite(m.rate_hz, "rate not finite");
  c.require(m.rate_hz > 0.0, Reject::kRange, "rate not positive");
  c.range(m.ticks, 0, INT64_MAX, "negative tick count").range(m.overruns, 0, m.ticks, "overruns outside [0, ticks]");
  c.range(m.consecutive_overruns, 0, INT32_MAX, "negative consecutive overruns");
  c.range(m.worst_lateness_ns, 0, INT64_MAX, "negative lateness").range(m.last_tick_ns, 0, INT64_MAX, "negative tick time");
  c.range(m.worst_tick_ns, 0, INT64_MAX, "negative tick time").range(m.read_failures, 0, INT64_MAX, "negative read failures");
  c.range(m.wall_overruns, 0, m.ticks, "wall overruns outside [0, ticks]").range(m.worst_wall_lateness_ns, 0, INT64_MAX, "negative wall lateness");
  c.range(m.stats_window_samples, 0, INT32_MAX, "negative window").range(m.stats_windows, 0, INT64_MAX, "negative windows");
  c.finite(m.period_mean_ns, "period mean not finite").finite(m.period_sd_ns, "period sd not finite");
  c.finite(m.compute_mean_ns, "compute mean not finite").finite(m.compute_sd_ns, "compute sd not finite");
  c.require(m.period_sd_ns >= 0.0 && m.compute_sd_ns >= 0.0, Reject::kRange, "negative standard deviation");
  c.require(m.period_min_ns <= m.period_max_ns && m.compute_min_ns <= m.compute_max_ns, Reject::kRange,
            "period statistics: minimum above maximum");
  return c.verdict();
}

Verdict check_message(const suture_msgs_fault_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).range(m.source, SUTURE_MSGS_FAULT_T_SOURCE_HAL, SUTURE_MSGS_FAULT_T_SOURCE_OPERATOR, "unknown fault source");
  c.range(m.arm, -1, HAL_ARM_COUNT - 1, "arm id out of range");
  // Faults travel on one channel for every arm: expected_arm is not applied here.
  c.boolean(m.active, "active not 0/1").length(m.text_length, 96, "text length beyond 96");
  return c.verdict();
}

}  // namespace suture::msgs

namespace suture::msgs {

Verdict check_message(const suture_msgs_channel_counters_t& m, const ContentLimits& limits) {
  Checker c(limits);
  c.header(m).arm(m.arm, 0, 1).boolean(m.authenticated, "authenticated not 0/1");
  c.range(m.received, 0, INT64_MAX, "negative received count").range(m.accepted, 0, m.received, "accepted outside [0, received]");
  c.range(m.rejected, 0, m.received, "rejected outside [0, received]").range(m.lost, 0, INT64_MAX, "negative lost count");
  c.length(m.reason_count, 32, "reason count beyond 32");
  for (int i = 0; i < 32; ++i) {
    c.require(i < m.reason_count ? m.by_reason[i] >= 0 : m.by_reason[i] == 0, Reject::kRange,
              "reason counts negative, or set past reason_count");
  }
  return c.verdict();
}

void fill_channel_counters(const ChannelCounters& counters, int arm, bool authenticated, suture_msgs_channel_counters_t* m) {
  m->arm = static_cast<int8_t>(arm);
  m->authenticated = authenticated;
  m->received = static_cast<int64_t>(counters.received);
  m->accepted = static_cast<int64_t>(counters.accepted);
  m->rejected = static_cast<int64_t>(counters.rejected);
  m->lost = static_cast<int64_t>(counters.lost);
  static_assert(kRejectCount <= 32, "channel_counters_t holds 32 reasons");
  m->reason_count = static_cast<int8_t>(kRejectCount);
  for (int i = 0; i < 32; ++i) m->by_reason[i] = i < kRejectCount ? static_cast<int64_t>(counters.by_reason[i]) : 0;
}

}  // namespace suture::msgs
