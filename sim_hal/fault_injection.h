// Faults injected into the simulated backend by name, start time and optional duration.
//
// A fault is active for simulated times t with start_ns <= t < start_ns + duration_ns
// (duration_ns <= 0: until cleared). Data faults are applied by read() to the frame it builds,
// so a fault starting at a tick's time is visible in exactly that tick's frame and in none
// before it.
//
//   name                  target        what the input frame shows
//   sensor_dropout        arm [, axis]  the arm's (axis') values are those of the previous frame,
//                                       with HAL_AXIS_STALE set
//   frozen_encoder        arm, axis     the axis position repeats the previous frame's value
//   encoder_jump          arm, axis     the axis position is offset by `jump` (rad or m)
//   nan_reading           arm [, axis]  position, velocity and effort are NaN
//   force_sensor_invalid  PSM1/PSM2     trocar[psm].valid = 0, forces held at the previous frame's
//   stale_frame           -             read() returns the previous frame, same sequence number
//   amplifier_fault       arm [, axis]  HAL_AXIS_AMPLIFIER_FAULT on the axis; the whole arm stops
//                                       responding (zero effort, brakes where fitted)
//   late_read             -             read() takes `delay_ns` of extra simulated time before it
//                                       samples: the frame's timestamp and the clock jump ahead,
//                                       and the tick overruns. Applies to every read while active
//                                       (a duration of 1 ns at a tick's time delays that one read).
// axis = -1 means every axis of the arm. `reported` (default true) makes the backend say so: the
// fault's bit in hal_methods.faults() (sensor faults: HAL_FAULT_SENSOR; dropout, stale_frame,
// late_read: HAL_FAULT_COMMUNICATION; amplifier_fault: HAL_FAULT_AMPLIFIER) and, for the encoder
// faults (frozen_encoder, encoder_jump, nan_reading), HAL_AXIS_ENCODER_FAULT on the axis, as the
// dVRK's encoder/potentiometer check would. Unreported, only the data show it.
//
// Capacity is fixed; nothing allocates after construction except inject()'s error text.
#pragma once

#include <cstdint>
#include <string>

#include "hal/hal.h"

namespace suture::sim {

enum class FaultKind : uint8_t {
  kSensorDropout,
  kFrozenEncoder,
  kEncoderJump,
  kNanReading,
  kForceSensorInvalid,
  kStaleFrame,
  kAmplifierFault,
  kLateRead,
  kCount
};

const char* fault_kind_name(FaultKind kind);
// Returns false for an unknown name.
bool fault_kind_from_name(const char* name, FaultKind* kind);

struct FaultSpec {
  FaultKind kind = FaultKind::kSensorDropout;
  int arm = -1;              // hal_arm; force_sensor_invalid: HAL_ARM_PSM1 or HAL_ARM_PSM2
  int axis = -1;             // -1: every axis
  int64_t start_ns = 0;      // simulated time
  int64_t duration_ns = 0;   // <= 0: until cleared
  double jump = 0.0;         // encoder_jump: offset, rad or m
  int64_t delay_ns = 0;      // late_read: extra time per read
  bool reported = true;
};

class FaultInjector {
 public:
  static constexpr int kCapacity = 64;

  // Arms and their axis counts, to validate specs (axis_count 0 = arm absent).
  void set_arms(const int axis_count[HAL_ARM_COUNT]);

  // Returns the fault's id (>= 0), or -1 with *error set (bad target, full).
  int inject(const FaultSpec& spec, std::string* error);
  int inject(const char* name, int arm, int axis, int64_t start_ns, int64_t duration_ns, std::string* error);
  void clear(int id);
  void clear_all();

  bool active(int id, int64_t now_ns) const;
  int count() const { return count_; }

  // Queries of the backend at simulated time now_ns.
  // The extra time of a read at now_ns (late_read); *message (if given) names the fault.
  int64_t read_delay_ns(int64_t now_ns, const char** message) const;
  bool stale_frame(int64_t now_ns) const;
  bool amplifier_failed(int arm, int64_t now_ns) const;
  // Applies the data faults to `frame`, built from the true state; `previous` is the frame read
  // before (its values stand in for frozen and dropped-out readings).
  void apply(int64_t now_ns, const hal_input_frame& previous, hal_input_frame& frame) const;
  // HAL_FAULT_* bits of the reported faults active at now_ns. Of the one that started last,
  // *message gets the description and *started_ns the start (both left alone when none is).
  uint32_t active_bits(int64_t now_ns, const char** message, int64_t* started_ns) const;

 private:
  struct Entry {
    FaultSpec spec;
    bool in_use = false;
    char message[160] = {};
  };
  bool is_active(const Entry& entry, int64_t now_ns) const;

  Entry entries_[kCapacity];
  int count_ = 0;
  int axis_count_[HAL_ARM_COUNT] = {};
};

}  // namespace suture::sim
