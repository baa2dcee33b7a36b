// The periodic control loop: one tick per period, sleeping to absolute deadlines on the HAL clock.
//
//   read input frame, read the HAL's fault report -> controller -> write output frame
//   -> telemetry hook -> sleep to deadline
//
// One direction, one pass. All state lives in this struct and in what the caller allocated
// before start(); a tick allocates nothing and makes no system call of its own (the HAL's
// read/write/sleep are the backend's business). A tick that ends after its deadline is an
// overrun: counted, its lateness recorded, and the schedule re-phased so that the loop never
// runs a burst of catch-up ticks; too many in a row is a fault, and from then on every output
// frame is the safe state.
//
// Wall-clock accounting beside it: a simulated HAL's clock stands still during a tick, so a tick
// that took 5 ms of real time is no overrun on the HAL clock. With LoopSettings::wall_clock_ns
// set (app/ passes CLOCK_MONOTONIC; core includes no platform header), the loop reads it at the
// start of a tick and after the telemetry hook (the two clock reads it always made) and counts
// a wall overrun when that span exceeds one period. Wall overruns are reported (statistics,
// loop/stats), not a fault: on a real HAL its clock is the wall clock and `overruns` latches.
// What they do not see is time the thread waited to be scheduled between ticks.
//
// Period statistics in the dVRK's manner (its mtsIntervalStatistics, published as
// period_statistics): over a window of LoopSettings::stats_window_ticks ticks, the mean, standard
// deviation (population: the root of the mean squared deviation), minimum and maximum of the
// period (wall clock from one tick's start to the next one's) and of the compute time (read..
// telemetry, last_tick_ns). Each full window replaces the previous one in LoopStatistics and the
// next window starts empty; nothing is allocated (Welford's running mean and sum of squares).
#pragma once

#include <cstdint>

#include "hal/hal.h"

namespace suture {

// Mean, standard deviation (population), minimum and maximum of `samples` intervals, ns.
struct IntervalStatistics {
  double mean_ns = 0.0;
  double sd_ns = 0.0;
  int64_t min_ns = 0;
  int64_t max_ns = 0;
  uint32_t samples = 0;
};

// Welford's running mean and sum of squared deviations: numerically stable, no allocation.
class IntervalAccumulator {
 public:
  void add(int64_t sample_ns);
  uint32_t count() const { return count_; }
  IntervalStatistics result() const;
  void reset() { *this = IntervalAccumulator(); }

 private:
  uint32_t count_ = 0;
  double mean_ = 0.0;
  double m2_ = 0.0;
  int64_t min_ = 0;
  int64_t max_ = 0;
};

struct LoopStatistics {
  uint64_t ticks = 0;
  uint64_t overruns = 0;
  uint32_t consecutive_overruns = 0;
  int64_t worst_lateness_ns = 0;     // how far past its deadline the worst tick ended
  uint64_t last_overrun_tick = 0;
  int64_t last_overrun_time_ns = 0;  // HAL clock
  int64_t last_tick_ns = 0;          // wall-clock cost of read..telemetry of the latest tick
  int64_t worst_tick_ns = 0;
  uint64_t read_failures = 0;
  // Wall clock (LoopSettings::wall_clock_ns; all 0 without it): ticks whose read..telemetry took
  // longer than a period, by how much the worst did, and the latest such tick.
  uint64_t wall_overruns = 0;
  int64_t worst_wall_lateness_ns = 0;
  uint64_t last_wall_overrun_tick = 0;
  // The latest full window of period statistics (windows == 0: none yet; wall clock only).
  IntervalStatistics period;
  IntervalStatistics compute;
  uint64_t windows = 0;
};

enum class LoopFault : uint32_t {
  kNone = 0,
  kOverruns = 1u << 0,     // more than max_consecutive_overruns in a row
  kReadFailed = 1u << 1,   // the HAL returned no valid input frame
  kWriteFailed = 1u << 2,
  kController = 1u << 3,   // the controller asked for the safe state
};

struct LoopSettings {
  double rate_hz = 1000.0;
  uint32_t max_consecutive_overruns = 10;
  // Monotonic wall clock, ns; must not allocate or block (a vDSO clock read). nullptr: no wall
  // accounting (last_tick_ns, worst_tick_ns and the wall_* statistics stay 0).
  int64_t (*wall_clock_ns)() = nullptr;
  // Ticks per window of the period statistics; 0: one second's worth (rate_hz ticks).
  uint32_t stats_window_ticks = 0;
};

// What runs inside a tick. `controller` fills the output frame from the input frame and returns
// false to latch a controller fault (the loop then writes the safe state). `telemetry` sees the
// finished tick; it must be cheap and must not block. The statistics it sees cover the ticks
// before this one: a tick's lateness and cost are known only once its telemetry has run.
// `hal_faults` (optional) gets the backend's fault report of this tick (hal_methods.faults, read
// right after the input frame) before the controller runs, so that the controller's safe-state
// decision sees it.
struct LoopCallbacks {
  void* context = nullptr;
  void (*hal_faults)(void* context, const hal_fault_report& report) = nullptr;
  bool (*controller)(void* context, const hal_input_frame& in, hal_output_frame& out) = nullptr;
  void (*telemetry)(void* context, const hal_input_frame& in, const hal_output_frame& out,
                    const LoopStatistics& stats, uint32_t faults) = nullptr;
};

// Every arm amplifier off: what the robot does on any fault.
void fill_safe_output(const hal_input_frame& in, hal_output_frame& out);

class ControlLoop {
 public:
  // Start-up. Returns false if the settings are unusable (a non-positive rate).
  bool start(const hal_handle& hal, const LoopSettings& settings, const LoopCallbacks& callbacks);
  // One period: the tick and the sleep to the next deadline.
  void step();
  // Runs `count` periods, or until *stop becomes true if stop is given.
  void run(uint64_t count, const volatile bool* stop = nullptr);

  const LoopStatistics& statistics() const { return stats_; }
  uint32_t faults() const { return faults_; }
  int64_t period_ns() const { return period_ns_; }
  const hal_input_frame& last_input() const { return in_; }
  const hal_output_frame& last_output() const { return out_; }
  // The backend's fault report of the latest tick (zero when the backend has no faults()).
  const hal_fault_report& hal_faults() const { return hal_report_; }

 private:
  hal_handle hal_{};
  LoopSettings settings_;
  LoopCallbacks callbacks_;
  int64_t period_ns_ = 0;
  int64_t next_deadline_ns_ = 0;
  uint32_t faults_ = 0;
  uint8_t watchdog_ = 0;
  LoopStatistics stats_;
  hal_input_frame in_{};
  hal_output_frame out_{};
  hal_fault_report hal_report_{};
  uint32_t window_ticks_ = 0;
  int64_t previous_wall_start_ = 0;
  IntervalAccumulator period_window_;
  IntervalAccumulator compute_window_;
};

}  // namespace suture
