#include "core/loop/control_loop.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace suture {

void fill_safe_output(const hal_input_frame& in, hal_output_frame& out) {
  out.sequence = in.sequence;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    hal_arm_output& arm = out.arm[a];
    arm.mode = HAL_MODE_DISABLED;
    arm.amplifier_enable = 0;
    for (int i = 0; i < HAL_MAX_AXES; ++i) {
      arm.effort[i] = 0.0;
      arm.velocity[i] = 0.0;
      arm.position[i] = in.arm[a].position[i];
    }
  }
}

void IntervalAccumulator::add(int64_t sample_ns) {
  ++count_;
  const double x = static_cast<double>(sample_ns);
  const double delta = x - mean_;
  mean_ += delta / count_;
  m2_ += delta * (x - mean_);
  if (count_ == 1 || sample_ns < min_) min_ = sample_ns;
  if (count_ == 1 || sample_ns > max_) max_ = sample_ns;
}

IntervalStatistics IntervalAccumulator::result() const {
  IntervalStatistics r;
  r.samples = count_;
  if (count_ == 0) return r;
  r.mean_ns = mean_;
  r.sd_ns = std::sqrt(m2_ > 0.0 ? m2_ / count_ : 0.0);
  r.min_ns = min_;
  r.max_ns = max_;
  return r;
}

bool ControlLoop::start(const hal_handle& hal, const LoopSettings& settings, const LoopCallbacks& callbacks) {
  if (!(settings.rate_hz > 0.0) || !hal.methods || !callbacks.controller) return false;
  hal_ = hal;
  settings_ = settings;
  callbacks_ = callbacks;
  period_ns_ = static_cast<int64_t>(std::llround(1e9 / settings.rate_hz));
  next_deadline_ns_ = hal_.methods->now_ns(hal_.backend) + period_ns_;
  faults_ = 0;
  stats_ = LoopStatistics{};
  window_ticks_ = settings.stats_window_ticks > 0
                      ? settings.stats_window_ticks
                      : static_cast<uint32_t>(std::max(1.0, std::round(settings.rate_hz)));
  previous_wall_start_ = 0;
  period_window_.reset();
  compute_window_.reset();
  std::memset(&in_, 0, sizeof in_);
  std::memset(&out_, 0, sizeof out_);
  std::memset(&hal_report_, 0, sizeof hal_report_);
  return true;
}

void ControlLoop::step() {
  const hal_methods& hal = *hal_.methods;
  const int64_t wall_start = settings_.wall_clock_ns ? settings_.wall_clock_ns() : 0;

  if (hal.read(hal_.backend, &in_) != 0) {
    ++stats_.read_failures;
    faults_ |= static_cast<uint32_t>(LoopFault::kReadFailed);
  }
  if (hal.faults) hal.faults(hal_.backend, &hal_report_);
  if (callbacks_.hal_faults) callbacks_.hal_faults(callbacks_.context, hal_report_);
  if (faults_ == 0) {
    if (!callbacks_.controller(callbacks_.context, in_, out_)) faults_ |= static_cast<uint32_t>(LoopFault::kController);
  }
  if (faults_ != 0) fill_safe_output(in_, out_);
  out_.sequence = in_.sequence;
  watchdog_ ^= 1u;
  out_.watchdog_kick = watchdog_;
  if (hal.write(hal_.backend, &out_) != 0) {
    faults_ |= static_cast<uint32_t>(LoopFault::kWriteFailed);
  }

  ++stats_.ticks;
  if (callbacks_.telemetry) callbacks_.telemetry(callbacks_.context, in_, out_, stats_, faults_);

  if (settings_.wall_clock_ns) {
    stats_.last_tick_ns = settings_.wall_clock_ns() - wall_start;
    if (stats_.last_tick_ns > stats_.worst_tick_ns) stats_.worst_tick_ns = stats_.last_tick_ns;
    const int64_t wall_lateness = stats_.last_tick_ns - period_ns_;
    if (wall_lateness > 0) {
      ++stats_.wall_overruns;
      stats_.last_wall_overrun_tick = stats_.ticks;
      if (wall_lateness > stats_.worst_wall_lateness_ns) stats_.worst_wall_lateness_ns = wall_lateness;
    }
    if (stats_.ticks > 1) period_window_.add(wall_start - previous_wall_start_);
    previous_wall_start_ = wall_start;
    compute_window_.add(stats_.last_tick_ns);
    if (compute_window_.count() >= window_ticks_) {
      stats_.period = period_window_.result();
      stats_.compute = compute_window_.result();
      ++stats_.windows;
      period_window_.reset();
      compute_window_.reset();
    }
  }

  const int64_t tick_end = hal.now_ns(hal_.backend);
  const int64_t lateness = tick_end - next_deadline_ns_;
  if (lateness > 0) {
    ++stats_.overruns;
    ++stats_.consecutive_overruns;
    stats_.last_overrun_tick = stats_.ticks;
    stats_.last_overrun_time_ns = tick_end;
    if (lateness > stats_.worst_lateness_ns) stats_.worst_lateness_ns = lateness;
    if (stats_.consecutive_overruns > settings_.max_consecutive_overruns) {
      faults_ |= static_cast<uint32_t>(LoopFault::kOverruns);
    }
    // Re-phase: skip the deadlines already missed instead of running catch-up ticks.
    next_deadline_ns_ += (lateness / period_ns_ + 1) * period_ns_;
  } else {
    stats_.consecutive_overruns = 0;
  }
  hal.sleep_until(hal_.backend, next_deadline_ns_);
  next_deadline_ns_ += period_ns_;
}

void ControlLoop::run(uint64_t count, const volatile bool* stop) {
  for (uint64_t i = 0; i < count; ++i) {
    if (stop && *stop) break;
    step();
  }
}

}  // namespace suture
