// One arm on its boards: which board and slot carries each axis, and the conversions between
// register counts and SI units (docs/fpga.md, "Conversions"). Shared by the backend and the
// emulator, built once at start-up from the configuration (/hal/fpga/arms/<NAME>/...).
//
// Actuator and joint spaces: encoders, potentiometers and motor currents belong to actuators;
// the HAL speaks joints. With the actuator-to-joint coupling C (identity but for one 4x4 block):
//   q_joint = C q_actuator,  qd_joint = C qd_actuator,  tau_actuator = C^T tau_joint
// (the power tau . qd is the same in both), hence tau_joint = C^-T tau_actuator.
// Motor current: I = tau_actuator / torque_constant.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

#include "hal/fpga/fpga_config.h"
#include "core/model/model.h"
#include "hal/fpga/fpga_registers.h"

namespace suture::fpga {

constexpr int kArmAxes = 8;

struct ArmMap {
  int axes = 0;
  int board[2] = {-1, -1};
  int board_count = 0;                 // boards the axes occupy (1 or 2)
  double encoder_cpu[kArmAxes] = {};   // counts per actuator unit
  double pot_cpu[kArmAxes] = {};
  double pot_offset[kArmAxes] = {};
  double dac_cpa[kArmAxes] = {};       // counts per ampere
  double torque_constant[kArmAxes] = {};
  double current_limit[kArmAxes] = {};
  bool driven[kArmAxes] = {};          // has a motor (current_limit > 0)
  bool prismatic[kArmAxes] = {};       // the actuator moves in m
  double coupling[kArmAxes][kArmAxes] = {};          // C: joint from actuator
  double coupling_inverse[kArmAxes][kArmAxes] = {};  // C^-1

  int board_of(int axis) const { return board[axis / kAxesPerBoard]; }
  static int slot_of(int axis) { return axis % kAxesPerBoard; }
};

// Checks and builds. `prismatic[i]`: joint i is prismatic (an actuator outside the coupling
// block is prismatic with its joint; inside it, revolute). false with one line in *error naming
// the key (/hal/fpga/arms/<NAME>/...) and what is wrong.
bool build_arm_map(const FpgaArmConfig& config, const char* arm_name, int axes, const bool prismatic[kArmAxes],
                   ArmMap* map, std::string* error);
// The joint types of a model, for build_arm_map.
void joint_prismatic(const RobotModel& model, bool prismatic[kArmAxes]);

// y = M x and y = M^T x over the first n entries.
inline void multiply(const double (&m)[kArmAxes][kArmAxes], int n, const double* x, double* y) {
  for (int r = 0; r < n; ++r) {
    double sum = 0.0;
    for (int c = 0; c < n; ++c) sum += m[r][c] * x[c];
    y[r] = sum;
  }
}
inline void multiply_transpose(const double (&m)[kArmAxes][kArmAxes], int n, const double* x, double* y) {
  for (int c = 0; c < n; ++c) {
    double sum = 0.0;
    for (int r = 0; r < n; ++r) sum += m[r][c] * x[r];
    y[c] = sum;
  }
}
inline void joint_from_actuator(const ArmMap& m, const double* actuator, double* joint) {
  multiply(m.coupling, m.axes, actuator, joint);
}
inline void actuator_from_joint(const ArmMap& m, const double* joint, double* actuator) {
  multiply(m.coupling_inverse, m.axes, joint, actuator);
}
inline void actuator_torque_from_joint(const ArmMap& m, const double* joint, double* actuator) {
  multiply_transpose(m.coupling, m.axes, joint, actuator);
}
inline void joint_torque_from_actuator(const ArmMap& m, const double* actuator, double* joint) {
  multiply_transpose(m.coupling_inverse, m.axes, actuator, joint);
}

// ---- Register encodings (docs/fpga.md) --------------------------------------------------------
inline int32_t saturate_int32(double x) {
  if (!(x == x)) return INT32_MIN;  // NaN: the most negative count, far from any real position
  if (x >= 2147483647.0) return INT32_MAX;
  if (x <= -2147483648.0) return INT32_MIN;
  return static_cast<int32_t>(std::llround(x));
}
inline uint32_t saturate_uint16(double x) {
  if (!(x == x)) return 0;
  if (x >= 65535.0) return 0xFFFFu;
  if (x <= 0.0) return 0;
  return static_cast<uint32_t>(std::llround(x));
}
inline uint32_t encode_encoder(double position, double cpu) { return static_cast<uint32_t>(saturate_int32(position * cpu)); }
inline double decode_encoder(uint32_t reg, double cpu) { return static_cast<int32_t>(reg) / cpu; }
inline uint32_t encode_velocity(double velocity, double cpu) {
  return static_cast<uint32_t>(saturate_int32(velocity * cpu * kVelocityScale));
}
inline double decode_velocity(uint32_t reg, double cpu) { return static_cast<int32_t>(reg) / (cpu * kVelocityScale); }
inline uint32_t encode_current(double amperes, double cpa) { return saturate_uint16(kCurrentZero + amperes * cpa); }
inline double decode_current(uint32_t reg, double cpa) {
  return (static_cast<double>(reg & 0xFFFFu) - static_cast<double>(kCurrentZero)) / cpa;
}
inline uint32_t encode_pot(double position, double cpu, double offset) { return saturate_uint16(offset + position * cpu); }
inline double decode_pot(uint32_t reg, double cpu, double offset) {
  return (static_cast<double>(reg & 0xFFFFu) - offset) / cpu;
}
inline uint32_t encode_aux_force(double newtons) { return static_cast<uint32_t>(saturate_int32(newtons / kAuxNewtonsPerCount)); }
inline double decode_aux_force(uint32_t reg) { return static_cast<int32_t>(reg) * kAuxNewtonsPerCount; }

}  // namespace suture::fpga
