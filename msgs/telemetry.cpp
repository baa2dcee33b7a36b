#include "msgs/telemetry.h"

#include <chrono>
#include <cmath>
#include <cstring>

namespace suture::msgs {

// ---------------------------------------------------------------- conversions

void pose_to_fields(const Pose& pose, double* position, double* q) {
  for (int i = 0; i < 3; ++i) position[i] = pose.p[i];
  Eigen::Quaterniond quat(pose.R);
  quat.normalize();
  if (quat.w() < 0.0) quat.coeffs() = -quat.coeffs();
  q[0] = quat.w();
  q[1] = quat.x();
  q[2] = quat.y();
  q[3] = quat.z();
}

Pose pose_from_fields(const double* position, const double* q) {
  Pose pose;
  pose.p = Vec3(position[0], position[1], position[2]);
  Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
  const double n = quat.norm();
  pose.R = n > 0.0 && std::isfinite(n) ? Mat3(Eigen::Quaterniond(quat.coeffs() / n).toRotationMatrix()) : Mat3::Identity();
  return pose;
}

void set_fault_text(suture_msgs_fault_t& msg, const char* text) {
  constexpr int kCapacity = static_cast<int>(sizeof msg.text);
  int n = 0;
  if (text) {
    while (n < kCapacity && text[n]) ++n;
    // Truncated inside a UTF-8 sequence (the first byte left out is a continuation byte,
    // 10xxxxxx): cut before that sequence's lead byte instead.
    auto continuation = [&](int i) { return (static_cast<unsigned char>(text[i]) & 0xC0) == 0x80; };
    if (n == kCapacity && text[n] && continuation(n)) {
      while (n > 0 && continuation(n)) --n;
    }
  }
  std::memset(msg.text, 0, sizeof msg.text);
  std::memcpy(msg.text, text ? text : "", static_cast<size_t>(n));
  msg.text_length = static_cast<int16_t>(n);
}

// ---------------------------------------------------------------- telemetry

Telemetry::~Telemetry() { stop_worker(); }

bool Telemetry::open(Bus& bus, const TelemetrySettings& settings, std::string* error) {
  stop_worker();
  settings_ = settings;
  if (settings_.decimation == 0) settings_.decimation = 1;
  if (!(settings_.rate_hz > 0.0)) {
    if (error) *error = "telemetry: rate_hz must be positive";
    return false;
  }
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (!joint_state_[a].open(bus, channel::measured_js(a), error)) return false;
  }
  if (!loop_stats_.open(bus, settings_.loop_stats_channel, error)) return false;
  std::memset(&joint_state_msg_, 0, sizeof joint_state_msg_);
  std::memset(&loop_stats_msg_, 0, sizeof loop_stats_msg_);
  ticks_ = snapshots_ = 0;
  head_ = tail_ = 0;
  dropped_ = 0;
  ring_.reset();
  ring_mask_ = 0;
  if (settings_.deferred) {
    uint32_t depth = 1;
    while (depth < settings_.queue_depth && depth < (1u << 20)) depth <<= 1;
    ring_.reset(new Snapshot[depth]());
    ring_mask_ = depth - 1;
  }
  return true;
}

void Telemetry::on_tick(const hal_input_frame& in, const hal_output_frame& /*out*/, const LoopStatistics& stats,
                        uint32_t faults) {
  const uint64_t tick = ticks_++;
  if (tick % settings_.decimation != 0) return;
  ++snapshots_;
  if (!ring_) {
    publish_snapshot(in, stats, faults);
    return;
  }
  const uint64_t head = head_.load(std::memory_order_relaxed);
  if (head - tail_.load(std::memory_order_acquire) > ring_mask_) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  Snapshot& s = ring_[head & ring_mask_];
  s.in = in;
  s.stats = stats;
  s.faults = faults;
  head_.store(head + 1, std::memory_order_release);
}

int Telemetry::drain(int max) {
  if (!ring_) return 0;
  int n = 0;
  uint64_t tail = tail_.load(std::memory_order_relaxed);
  while (n < max && tail != head_.load(std::memory_order_acquire)) {
    const Snapshot& s = ring_[tail & ring_mask_];
    publish_snapshot(s.in, s.stats, s.faults);
    tail_.store(++tail, std::memory_order_release);
    ++n;
  }
  return n;
}

bool Telemetry::start_worker(int poll_ms) {
  if (!ring_) return false;
  return worker_.start([this] { drain(); }, poll_ms);
}

void Telemetry::stop_worker() { worker_.stop(); }

uint64_t Telemetry::publish_failures() const {
  uint64_t n = loop_stats_.failures();
  for (const auto& p : joint_state_) n += p.failures();
  return n;
}

void Telemetry::publish_snapshot(const hal_input_frame& in, const LoopStatistics& stats, uint32_t faults) {
  if (settings_.joint_states) {
    suture_msgs_joint_state_t& m = joint_state_msg_;
    for (int a = 0; a < HAL_ARM_COUNT; ++a) {
      const hal_arm_input& arm = in.arm[a];
      if (!arm.present) continue;
      const int count = arm.axis_count <= HAL_MAX_AXES ? arm.axis_count : HAL_MAX_AXES;
      m.hal_time_ns = in.timestamp_ns;
      m.hal_sequence = static_cast<int64_t>(in.sequence);
      m.arm = static_cast<int8_t>(a);
      m.count = static_cast<int8_t>(count);
      for (int i = 0; i < HAL_MAX_AXES; ++i) {
        const bool used = i < count;
        m.position[i] = used ? arm.position[i] : 0.0;
        m.velocity[i] = used ? arm.velocity[i] : 0.0;
        m.effort[i] = used ? arm.effort[i] : 0.0;
        m.axis_status[i] = used ? static_cast<int32_t>(arm.axis_status[i]) : 0;
      }
      joint_state_[a].publish(m);
    }
  }
  if (settings_.loop_stats) {
    suture_msgs_loop_stats_t& m = loop_stats_msg_;
    m.hal_time_ns = in.timestamp_ns;
    m.hal_sequence = static_cast<int64_t>(in.sequence);
    m.rate_hz = settings_.rate_hz;
    m.ticks = static_cast<int64_t>(stats.ticks);
    m.overruns = static_cast<int64_t>(stats.overruns);
    m.consecutive_overruns = static_cast<int32_t>(stats.consecutive_overruns);
    m.worst_lateness_ns = stats.worst_lateness_ns;
    m.last_overrun_tick = static_cast<int64_t>(stats.last_overrun_tick);
    m.last_tick_ns = stats.last_tick_ns;
    m.worst_tick_ns = stats.worst_tick_ns;
    m.read_failures = static_cast<int64_t>(stats.read_failures);
    m.faults = static_cast<int32_t>(faults);
    m.wall_overruns = static_cast<int64_t>(stats.wall_overruns);
    m.worst_wall_lateness_ns = stats.worst_wall_lateness_ns;
    m.stats_window_samples = static_cast<int32_t>(stats.compute.samples);
    m.stats_windows = static_cast<int64_t>(stats.windows);
    m.period_mean_ns = stats.period.mean_ns;
    m.period_sd_ns = stats.period.sd_ns;
    m.period_min_ns = stats.period.min_ns;
    m.period_max_ns = stats.period.max_ns;
    m.compute_mean_ns = stats.compute.mean_ns;
    m.compute_sd_ns = stats.compute.sd_ns;
    m.compute_min_ns = stats.compute.min_ns;
    m.compute_max_ns = stats.compute.max_ns;
    loop_stats_.publish(m);
  }
}

void telemetry_hook(void* context, const hal_input_frame& in, const hal_output_frame& out, const LoopStatistics& stats,
                    uint32_t faults) {
  static_cast<Telemetry*>(context)->on_tick(in, out, stats, faults);
}

namespace {
bool chained_controller(void* context, const hal_input_frame& in, hal_output_frame& out) {
  auto* c = static_cast<LoopWithTelemetry*>(context);
  return c->controller ? c->controller(c->controller_context, in, out) : false;
}
void chained_telemetry(void* context, const hal_input_frame& in, const hal_output_frame& out, const LoopStatistics& stats,
                       uint32_t faults) {
  auto* c = static_cast<LoopWithTelemetry*>(context);
  if (c->telemetry) c->telemetry->on_tick(in, out, stats, faults);
}
}  // namespace

LoopCallbacks LoopWithTelemetry::loop_callbacks() {
  LoopCallbacks cb;
  cb.context = this;
  cb.controller = chained_controller;
  cb.telemetry = chained_telemetry;
  return cb;
}

// ---------------------------------------------------------------- assist messages

bool AssistPublisher::open(Bus& bus, std::string* error, const char* faults_channel) {
  return status.open(bus, channel::kAssistStatus, error) && stitch.open(bus, channel::kAssistStitch, error) &&
         metrics.open(bus, channel::kAssistMetrics, error) && faults.open(bus, faults_channel, error);
}

bool AssistPublisher::publish_status(const AssistStatusReport& r) {
  suture_msgs_assist_status_t& m = status_msg_;
  m.fsm_state = static_cast<int8_t>(r.fsm_state);
  m.paradigm = static_cast<int8_t>(r.paradigm);
  m.phase = static_cast<int8_t>(r.phase);
  int n = 0;
  for (; n < 6 && r.password[n]; ++n) m.password[n] = static_cast<int8_t>(r.password[n]);
  for (int i = n; i < 6; ++i) m.password[i] = 0;
  m.password_length = static_cast<int8_t>(n);
  m.sigma = r.sigma;
  m.sigma_f = r.sigma_f;
  m.stiffness = r.stiffness;
  m.has_stitch = r.has_stitch ? 1 : 0;
  if (r.has_stitch) {
    pose_to_fields(r.stitch_frame, m.stitch_position, m.stitch_orientation);
  } else {
    const double zero[3] = {0.0, 0.0, 0.0}, identity[4] = {1.0, 0.0, 0.0, 0.0};
    std::memcpy(m.stitch_position, zero, sizeof zero);
    std::memcpy(m.stitch_orientation, identity, sizeof identity);
  }
  m.instruction_id = static_cast<int16_t>(r.instruction_id);
  m.loop_faults = static_cast<int32_t>(r.loop_faults);
  m.hal_faults = static_cast<int32_t>(r.hal_faults);
  m.assist_faults = static_cast<int32_t>(r.assist_faults);
  return status.publish(m);
}

bool AssistPublisher::publish_stitch(const StitchReport& r) {
  suture_msgs_stitch_t& m = stitch_msg_;
  m.stitch_index = r.index;
  for (int i = 0; i < 3; ++i) {
    m.insertion_point[i] = r.insertion_point[i];
    m.extraction_point[i] = r.extraction_point[i];
  }
  pose_to_fields(r.frame, m.frame_position, m.frame_orientation);
  m.radius = r.radius;
  m.base_angle = r.base_angle;
  m.insertion_angle = r.insertion_angle;
  m.extraction_angle = r.extraction_angle;
  return stitch.publish(m);
}

bool AssistPublisher::publish_metrics(const MetricsReport& r) {
  suture_msgs_stitch_metrics_t& m = metrics_msg_;
  m.stitch_index = r.stitch_index;
  m.phase = static_cast<int8_t>(r.phase);
  m.paradigm = static_cast<int8_t>(r.paradigm);
  m.time_s = r.metrics.time_s;
  m.fnt_mean = r.metrics.fnt_mean_N;
  m.fnt_max = r.metrics.fnt_max_N;
  m.path_rms = r.metrics.path_rms_m;
  m.path_max = r.metrics.path_max_m;
  m.samples = static_cast<int32_t>(r.metrics.samples);
  m.success = r.metrics.success ? 1 : 0;
  return metrics.publish(m);
}

bool AssistPublisher::publish_fault(const FaultReport& r) {
  suture_msgs_fault_t& m = fault_msg_;
  m.code = r.code;
  m.source = static_cast<int8_t>(r.source);
  m.arm = r.arm;
  m.active = r.active ? 1 : 0;
  set_fault_text(m, r.text);
  return faults.publish(m);
}

}  // namespace suture::msgs
