// Conversions between the HAL's SI units and the integers on the bus, shared by the backend and
// the drive emulator so both ends round the same way. Out-of-range values saturate (a drive's
// current loop saturates the same way); non-finite ones are the caller's to refuse.
#pragma once

#include <cmath>
#include <cstdint>

#include "hal/hal.h"
#include "hal/socketcan/canopen.h"

namespace suture::can {

inline int64_t saturate(double x, double lo, double hi) {
  if (!(x > lo)) return static_cast<int64_t>(lo);
  if (!(x < hi)) return static_cast<int64_t>(hi);
  return static_cast<int64_t>(std::llround(x));
}

inline int32_t counts_from_position(double position, double counts_per_unit) {
  return static_cast<int32_t>(saturate(position * counts_per_unit, INT32_MIN, INT32_MAX));
}
inline double position_from_counts(int32_t counts, double counts_per_unit) { return counts / counts_per_unit; }

inline int16_t velocity_raw(double velocity, double lsb) {
  return static_cast<int16_t>(saturate(velocity / lsb, -32767, 32767));
}
inline double velocity_from_raw(int16_t raw, double lsb) { return raw * lsb; }
// The CSV target is 32 bits wide in the same unit.
inline int32_t velocity_target_raw(double velocity, double lsb) {
  return static_cast<int32_t>(saturate(velocity / lsb, INT32_MIN, INT32_MAX));
}

inline int16_t current_from_effort(double effort, double current_lsb_A, double torque_per_amp) {
  return static_cast<int16_t>(saturate(effort / (current_lsb_A * torque_per_amp), -32767, 32767));
}
inline double effort_from_current(int16_t raw, double current_lsb_A, double torque_per_amp) {
  return raw * current_lsb_A * torque_per_amp;
}

inline int16_t force_raw(double force_N, double lsb_N) {
  return static_cast<int16_t>(saturate(force_N / lsb_N, -32767, 32767));
}

inline uint8_t bits_from_console(const hal_console& c) {
  return static_cast<uint8_t>((c.coag ? kIoCoag : 0) | (c.clutch ? kIoClutch : 0) | (c.camera ? kIoCamera : 0) |
                              (c.camera_minus ? kIoCameraMinus : 0) | (c.camera_plus ? kIoCameraPlus : 0) |
                              (c.bicoag ? kIoBicoag : 0) | (c.operator_present ? kIoOperatorPresent : 0));
}
inline hal_console console_from_bits(uint8_t bits) {
  hal_console c{};
  c.coag = (bits & kIoCoag) ? 1 : 0;
  c.clutch = (bits & kIoClutch) ? 1 : 0;
  c.camera = (bits & kIoCamera) ? 1 : 0;
  c.camera_minus = (bits & kIoCameraMinus) ? 1 : 0;
  c.camera_plus = (bits & kIoCameraPlus) ? 1 : 0;
  c.bicoag = (bits & kIoBicoag) ? 1 : 0;
  c.operator_present = (bits & kIoOperatorPresent) ? 1 : 0;
  return c;
}

}  // namespace suture::can
