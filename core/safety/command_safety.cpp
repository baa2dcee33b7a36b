#include "core/safety/command_safety.h"

#include <cmath>
#include <cstdio>

#include "core/loop/control_loop.h"

namespace suture {
namespace {

// The first finding names the arm and axis, unless a refusal comes later: a refusal is named.
void note(SafetyReport& report, uint32_t finding, int arm, int axis) {
  if (report.findings == 0 || ((finding & kSafetyRefusals) && !report.refused())) {
    report.arm = arm;
    report.axis = axis;
  }
  report.findings |= finding;
}

bool clamp_abs(double& value, double limit) {
  if (!(limit > 0.0)) return false;
  if (value > limit) value = limit;
  else if (value < -limit) value = -limit;
  else return false;
  return true;
}

// Raises or lowers `value` into [lo, hi], the bounds widened to `measured` when the joint is
// already outside them.
bool clamp_to_range(double& value, double lo, double hi, double measured) {
  if (measured < lo) lo = measured;
  if (measured > hi) hi = measured;
  if (value < lo) value = lo;
  else if (value > hi) value = hi;
  else return false;
  return true;
}

// Only the fields the mode commands: an effort-mode frame may carry stale positions.
bool arm_is_finite(const hal_arm_output& arm, int dof) {
  const bool effort = arm.mode == HAL_MODE_EFFORT || arm.mode == HAL_MODE_POSITION;
  const bool position = arm.mode == HAL_MODE_POSITION;
  const bool velocity = arm.mode == HAL_MODE_POSITION || arm.mode == HAL_MODE_VELOCITY;
  for (int i = 0; i < dof; ++i) {
    if ((effort && !std::isfinite(arm.effort[i])) || (position && !std::isfinite(arm.position[i])) ||
        (velocity && !std::isfinite(arm.velocity[i]))) {
      return false;
    }
  }
  return true;
}

void check_arm(const ArmCommandLimits& lim, const hal_arm_input& measured, hal_arm_output& arm, int a,
               SafetyReport& report) {
  switch (arm.mode) {
    case HAL_MODE_EFFORT:
      for (int i = 0; i < lim.dof; ++i) {
        if (clamp_abs(arm.effort[i], lim.effort_max[i])) note(report, kSafetyClampedEffort, a, i);
      }
      break;
    case HAL_MODE_POSITION:
    case HAL_MODE_VELOCITY:
      for (int i = 0; i < lim.dof; ++i) {
        if (clamp_abs(arm.velocity[i], lim.velocity_max[i])) note(report, kSafetyClampedVelocity, a, i);
        if (arm.mode != HAL_MODE_POSITION) continue;
        const double q = measured.position[i];
        if (lim.position_max[i] > lim.position_min[i] &&
            clamp_to_range(arm.position[i], lim.position_min[i], lim.position_max[i], q)) {
          note(report, kSafetyClampedPosition, a, i);
        }
        if (i == lim.insertion_joint) {
          const double floor = q < lim.insertion_min ? q : lim.insertion_min;
          if (arm.position[i] < floor) {
            arm.position[i] = floor;
            note(report, kSafetyClampedDepth, a, i);
          }
        }
      }
      break;
    default:
      break;
  }
}

}  // namespace

ArmCommandLimits arm_command_limits(const RobotModel& model) {
  ArmCommandLimits lim;
  lim.present = true;
  lim.dof = model.dof < HAL_MAX_AXES ? model.dof : HAL_MAX_AXES;
  for (int i = 0; i < lim.dof; ++i) {
    lim.position_min[i] = model.position_min[i];
    lim.position_max[i] = model.position_max[i];
    lim.velocity_max[i] = model.velocity_max[i];
    lim.effort_max[i] = model.effort_max[i];
  }
  return lim;
}

SafetyReport command_safety_check(const CommandLimits& limits, const hal_input_frame& in, hal_output_frame& out) {
  SafetyReport report;
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    const ArmCommandLimits& lim = limits.arm[a];
    const hal_command_mode mode = out.arm[a].mode;
    if (!lim.present || (mode != HAL_MODE_EFFORT && mode != HAL_MODE_POSITION && mode != HAL_MODE_VELOCITY)) continue;
    if (!arm_is_finite(out.arm[a], lim.dof)) {
      note(report, kSafetyRefusedNonFinite, a, -1);
      continue;
    }
    check_arm(lim, in.arm[a], out.arm[a], a, report);
  }
  if (!report.refused() && limits.collision.limit_frame) {
    const CollisionOutcome outcome = limits.collision.limit_frame(limits.collision.context, in, out, &report.collision);
    if (outcome == CollisionOutcome::kRefused) note(report, kSafetyRefusedCollision, -1, -1);
    else if (outcome == CollisionOutcome::kScaled) note(report, kSafetyScaledCollision, -1, -1);
  }
  if (!report.refused() && limits.collision.frame_is_clear &&
      !limits.collision.frame_is_clear(limits.collision.context, in, out)) {
    note(report, kSafetyRefusedCollision, -1, -1);
  }
  if (!report.refused() && limits.plausibility &&
      !check_plausibility(*limits.plausibility, in, out, &report.plausibility)) {
    note(report, kSafetyRefusedImplausible, report.plausibility.arm, report.plausibility.axis);
  }
  if (report.refused()) fill_safe_output(in, out);
  return report;
}

void describe_safety_report(const SafetyReport& r, char* text, int size) {
  if (r.findings & kSafetyRefusedImplausible) {
    char why[160];
    describe_plausibility(r.plausibility, why, sizeof why);
    // The arm and axis are in `why`; the fault_t text holds 96 characters.
    std::snprintf(text, static_cast<size_t>(size), "implausible %s: frame refused", why);
    return;
  }
  const char* what = (r.findings & kSafetyRefusedNonFinite)   ? "non-finite command: frame refused"
                     : (r.findings & kSafetyRefusedCollision) ? "collision monitor: frame refused"
                     : (r.findings & kSafetyScaledCollision)  ? "collision monitor: commands scaled to the margin"
                     : (r.findings & kSafetyClampedDepth)     ? "insertion set-point raised to the remote-centre floor"
                     : (r.findings & kSafetyClampedPosition)  ? "position set-point clamped to the joint range"
                     : (r.findings & kSafetyClampedVelocity)  ? "velocity clamped to its limit"
                     : (r.findings & kSafetyClampedEffort)    ? "effort clamped to its limit"
                                                              : "command within limits";
  if (r.collision.outcome != CollisionOutcome::kClear && (r.findings & (kSafetyRefusedCollision | kSafetyScaledCollision))) {
    std::snprintf(text, static_cast<size_t>(size), "arm %d axis %d: %s: %s %.3f mm (%s %.3f mm) (findings 0x%x)", r.arm,
                  r.axis, what, r.collision.pair, r.collision.distance_m * 1e3,
                  r.collision.outcome == CollisionOutcome::kRefused ? "hard limit" : "margin",
                  r.collision.threshold_m * 1e3, static_cast<unsigned>(r.findings));
    return;
  }
  std::snprintf(text, static_cast<size_t>(size), "arm %d axis %d: %s (findings 0x%x)", r.arm, r.axis, what,
                static_cast<unsigned>(r.findings));
}

}  // namespace suture
