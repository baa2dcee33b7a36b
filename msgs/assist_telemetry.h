// Everything a controller process knows, on LCM: per arm <ARM>/state (master_state_t or
// slave_state_t), <ARM>/measured_cp and <ARM>/measured_cf (MTMs: MTMx/body/measured_cf, the
// operator's wrench; PSMs: the fused tool force); assist/status; assist/stitch once per accepted
// stitch, assist/metrics once per finished phase, and a fault_t on the faults channel whenever
// the assist's fault bits, its FSM's fault state, the loop's faults or the HAL's faults change
// (raised and cleared), plus any fault the process raises itself (raise_fault).
//
// The tick calls on_assist_tick (a process running the assist) or on_arms_tick (the master side,
// which has readings but no assist). Every `decimation` ticks it fills the messages into a slot
// of a preallocated ring; events (stitch, metrics, faults) are never decimated. A worker thread
// (start_worker) or a drain() call publishes the slots. With deferred = false the tick publishes
// at once (each message one sendmsg over udpm). A full ring drops the snapshot and counts it:
// the tick never waits. Nothing here allocates after open().
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "core/assist/assist_controller.h"
#include "core/robot/arm_set.h"
#include "msgs/assist_messages.h"
#include "msgs/drain_worker.h"
#include "msgs/lcm_bus.h"
#include "msgs/spsc_ring.h"
#include "msgs/telemetry.h"

namespace suture::msgs {

struct AssistTelemetrySettings {
  uint32_t decimation = 1;                               // arm and status messages every Nth tick
  bool arms[HAL_ARM_COUNT] = {true, true, true, true};   // whose messages this process publishes
  bool state_messages = true;   // <ARM>/state; false when the process publishes them itself each tick
  bool assist = true;           // assist/status, assist/stitch, assist/metrics
  bool deferred = true;
  uint32_t queue_depth = 256;   // snapshots the ring holds
  const char* faults_channel = channel::kFaults;
};

class AssistTelemetry {
 public:
  AssistTelemetry() = default;
  ~AssistTelemetry() { stop_worker(); }
  AssistTelemetry(const AssistTelemetry&) = delete;
  AssistTelemetry& operator=(const AssistTelemetry&) = delete;

  // Start-up: the publishers and the ring.
  bool open(Bus& bus, const AssistTelemetrySettings& settings, std::string* error);

  // The tick of a process running the assist; `in` is the frame the assist saw.
  void on_assist_tick(const AssistController& c, const hal_input_frame& in, uint32_t loop_faults, uint32_t hal_faults);
  // The tick of a process with arm readings but no assist (reading[arm] for the arms it owns).
  void on_arms_tick(const ArmSet& arms, const ArmReading* reading, const hal_input_frame& in, uint32_t loop_faults,
                    uint32_t hal_faults);
  // A fault the process raises or clears (fault_t.SOURCE_*); text is copied (at most 96 bytes).
  // From the tick's thread.
  void raise_fault(uint8_t source, int32_t code, int8_t arm, bool active, const char* text);

  int drain(int max = 1 << 30);
  bool start_worker(int poll_ms = 1);
  void stop_worker();

  uint64_t snapshots() const { return snapshots_; }
  uint64_t dropped() const { return ring_.dropped(); }
  uint64_t faults_raised() const { return faults_raised_; }
  uint64_t stitches_published() const { return stitch_count_; }

 private:
  static constexpr int kMaxFaults = 6;
  enum Part : uint32_t { kStatus = 1u << 8, kStitch = 1u << 9, kMetrics = 1u << 10 };
  struct FaultSlot {
    int32_t code;
    uint8_t source;
    int8_t arm;
    bool active;
    char text[97];
  };
  struct Snapshot {
    uint32_t parts = 0;  // bit a: arm a's messages; kStatus, kStitch, kMetrics
    suture_msgs_master_state_t master[2];
    suture_msgs_slave_state_t slave[2];
    suture_msgs_pose_t cp[HAL_ARM_COUNT];
    suture_msgs_wrench_t cf[HAL_ARM_COUNT];
    AssistStatusReport status;
    StitchReport stitch;
    MetricsReport metrics;
    int fault_count = 0;
    FaultSlot faults[kMaxFaults];
  };

  Snapshot* begin();                       // a slot, cleared, or null (full)
  void commit();
  void publish(const Snapshot& s);
  void add_fault(Snapshot& s, uint8_t source, int32_t code, int8_t arm, bool active, const char* text);
  void fill_arms(Snapshot& s, const ArmSet& arms, const ArmReading* reading, const hal_input_frame& in);
  void watch_faults(Snapshot* s, uint32_t assist_faults, bool fsm_fault, uint32_t loop_faults, uint32_t hal_faults,
                    bool* any,
                    const CollisionFinding* collision = nullptr, const PlausibilityFinding* plausibility = nullptr);

  AssistTelemetrySettings settings_;
  Publisher<suture_msgs_master_state_t> master_state_[2];
  Publisher<suture_msgs_slave_state_t> slave_state_[2];
  Publisher<suture_msgs_pose_t> cp_[HAL_ARM_COUNT];
  Publisher<suture_msgs_wrench_t> cf_[HAL_ARM_COUNT];
  AssistPublisher assist_;
  SpscRing<Snapshot> ring_;
  Snapshot inline_slot_;          // deferred = false: filled and published in place

  // Tick-side memory of what was published (events are published on change).
  uint64_t ticks_ = 0;
  uint64_t snapshots_ = 0;
  uint64_t faults_raised_ = 0;
  int stitch_count_ = 0;
  bool had_stitch_ = false;
  Vec3 last_insertion_point_ = Vec3::Zero(), last_extraction_point_ = Vec3::Zero();
  PhaseMetrics last_metrics_[2];
  uint32_t last_assist_faults_ = 0, last_loop_faults_ = 0, last_hal_faults_ = 0;
  bool last_fsm_fault_ = false;

  DrainWorker worker_;
};

}  // namespace suture::msgs
