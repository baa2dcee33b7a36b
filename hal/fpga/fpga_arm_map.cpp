#include "hal/fpga/fpga_arm_map.h"

#include <cstdio>

namespace suture::fpga {
namespace {

// Inverts the 4x4 block in place by Gauss-Jordan elimination with partial pivoting.
bool invert4(double (&a)[4][4]) {
  double inv[4][4] = {};
  for (int i = 0; i < 4; ++i) inv[i][i] = 1.0;
  for (int c = 0; c < 4; ++c) {
    int pivot = c;
    for (int r = c + 1; r < 4; ++r) {
      if (std::fabs(a[r][c]) > std::fabs(a[pivot][c])) pivot = r;
    }
    if (std::fabs(a[pivot][c]) < 1e-9) return false;
    for (int k = 0; k < 4; ++k) {
      std::swap(a[c][k], a[pivot][k]);
      std::swap(inv[c][k], inv[pivot][k]);
    }
    const double d = a[c][c];
    for (int k = 0; k < 4; ++k) {
      a[c][k] /= d;
      inv[c][k] /= d;
    }
    for (int r = 0; r < 4; ++r) {
      if (r == c) continue;
      const double f = a[r][c];
      for (int k = 0; k < 4; ++k) {
        a[r][k] -= f * a[c][k];
        inv[r][k] -= f * inv[c][k];
      }
    }
  }
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) a[r][c] = inv[r][c];
  }
  return true;
}

std::string key(const char* arm, const char* name) { return std::string("/hal/fpga/arms/") + arm + "/" + name; }

std::string number(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", x);
  return text;
}

}  // namespace

void joint_prismatic(const RobotModel& model, bool prismatic[kArmAxes]) {
  for (int i = 0; i < kArmAxes; ++i) prismatic[i] = i < model.dof && model.type[i] == JointType::kPrismatic;
}

bool build_arm_map(const FpgaArmConfig& config, const char* arm, int axes, const bool prismatic[kArmAxes], ArmMap* out,
                   std::string* error) {
  ArmMap m;
  if (axes < 1 || axes > kArmAxes) {
    *error = std::string(arm) + ": " + std::to_string(axes) + " axes; an arm has 1 to 8 on its boards";
    return false;
  }
  m.axes = axes;
  m.board_count = (axes + kAxesPerBoard - 1) / kAxesPerBoard;
  for (int b = 0; b < m.board_count; ++b) {
    const double value = config.boards[b];
    if (value != std::floor(value) || value < 0 || value >= kMaxBoards) {
      *error = key(arm, "boards") + "/" + std::to_string(b) + ": " + number(value) + " is not a board number (0 to " +
               std::to_string(kMaxBoards - 1) + ")";
      return false;
    }
    m.board[b] = static_cast<int>(value);
  }
  if (m.board_count == 2 && m.board[0] == m.board[1]) {
    *error = key(arm, "boards") + ": both halves on board " + std::to_string(m.board[0]);
    return false;
  }
  for (int i = 0; i < axes; ++i) {
    m.encoder_cpu[i] = config.encoder_counts_per_unit[i];
    m.pot_cpu[i] = config.pot_counts_per_unit[i];
    m.pot_offset[i] = config.pot_offset_counts[i];
    m.dac_cpa[i] = config.dac_counts_per_A[i];
    m.torque_constant[i] = config.torque_constant[i];
    m.current_limit[i] = config.current_limit_A[i];
    m.driven[i] = m.current_limit[i] > 0.0;
    if (m.driven[i] && !(m.torque_constant[i] > 0.0)) {
      *error = key(arm, "torque_constant") + "/" + std::to_string(i) + ": axis " + std::to_string(i) +
               " has a current limit but a torque constant of " + number(m.torque_constant[i]);
      return false;
    }
  }
  const int first = config.coupling_axis;
  if (first < 0 || first + 4 > axes) {
    *error = key(arm, "coupling_axis") + ": the block at axes " + std::to_string(first) + "-" +
             std::to_string(first + 3) + " does not fit the arm's " + std::to_string(axes) + " axes";
    return false;
  }
  for (int i = 0; i < kArmAxes; ++i) {
    m.coupling[i][i] = m.coupling_inverse[i][i] = 1.0;
  }
  double block[4][4];
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      block[r][c] = config.coupling[4 * r + c];
      m.coupling[first + r][first + c] = block[r][c];
    }
  }
  if (!invert4(block)) {
    *error = key(arm, "coupling") + ": the block is singular (no actuator positions for some joint positions)";
    return false;
  }
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m.coupling_inverse[first + r][first + c] = block[r][c];
  }
  for (int i = 0; i < axes; ++i) m.prismatic[i] = (i < first || i >= first + 4) && prismatic[i];
  *out = m;
  return true;
}

}  // namespace suture::fpga
