// The safety stage: the last stage of a tick before the output frame goes to the HAL. It is the
// one owner of the command limits, and it checks the frame the controller proposes, whatever
// computed it:
//
//   non-finite value (a position, velocity or effort the mode uses)   -> refused
//   collision monitor (the hook below) says no / under its hard limit -> refused
//   collision monitor: a pair brought under its margin              -> scaled to stop at it
//   effort beyond the URDF effort limit                            -> clamped to the limit
//   velocity beyond the URDF velocity limit                        -> clamped to the limit
//   position set-point outside the joint range                     -> clamped to the range
//   insertion set-point shallower than the remote-centre floor     -> raised to the floor
//   the plausibility check (last): a predicted velocity, acceleration, tool-tip workspace or
//   remote-centre depth past its limit (core/safety/plausibility.h) -> refused
//
// A refused frame is replaced by the safe state (every arm disabled, amplifiers off); the caller
// decides what the refusal means (the assisted tick: a controller fault, docs/ARCHITECTURE.md
// "Faults"). A clamp is reported, not a fault: the controller's own limits (slave IK) keep every
// command inside these in normal operation, so a clamp means two owners disagree.
//
// The joint range and the floor never pull a joint back: a joint already beyond a bound (the
// measurement says so) may be held where it is, never commanded further out. The floor is the
// slave IK's q2_min (Cartesian motion only with the tip 45 mm + 2 mm beyond the remote centre);
// below it the IK holds the measured position, which the floor then allows. URDF limits of 0
// mean "not given" and are not applied. No allocation.
#pragma once

#include <cstdint>

#include "core/model/model.h"
#include "core/safety/plausibility.h"
#include "hal/hal.h"

namespace suture {

struct ArmCommandLimits {
  bool present = false;
  int dof = 0;
  double position_min[HAL_MAX_AXES] = {};
  double position_max[HAL_MAX_AXES] = {};
  double velocity_max[HAL_MAX_AXES] = {};
  double effort_max[HAL_MAX_AXES] = {};
  int insertion_joint = -1;        // a PSM's insertion joint with a remote-centre floor, else -1
  double insertion_min = 0.0;      // the floor, m (q2_min)
};

constexpr int kCollisionPairNameLength = 64;

// What a collision monitor found in a frame: the pair nearest to (or past) its threshold.
enum class CollisionOutcome : int32_t {
  kClear = 0,    // every pair at or beyond its margin: the frame is unchanged
  kScaled = 1,   // a pair would have gone under its margin: the commands were scaled to stop there
  kRefused = 2,  // a pair under the hard limit: the frame is refused (the safe state)
};
struct CollisionFinding {
  CollisionOutcome outcome = CollisionOutcome::kClear;
  char pair[kCollisionPairNameLength] = {};  // "PSM1 shaft / PSM2 jaws", "PSM2 shaft / phantom"
  double distance_m = 0.0;                   // that pair's distance (the configuration checked)
  double threshold_m = 0.0;                  // the margin (scaled) or the hard limit (refused)
};

// Where a collision monitor plugs in: sees the measured frame and the proposed commands.
// - frame_is_clear: says whether they may go out (a refusal is kSafetyRefusedCollision).
// - limit_frame: may scale the commands in place (kSafetyScaledCollision, a fault but no stop)
//   or refuse the frame (kSafetyRefusedCollision), and says which pair and how far
//   (core/safety/collision_monitor.h installs this one). Called after the per-arm clamps, so it
//   checks what would really go out. No allocation.
// Either may be nullptr (the default, nothing installed): every frame may go out.
struct CollisionMonitor {
  void* context = nullptr;
  bool (*frame_is_clear)(void* context, const hal_input_frame& in, const hal_output_frame& out) = nullptr;
  CollisionOutcome (*limit_frame)(void* context, const hal_input_frame& in, hal_output_frame& out,
                                  CollisionFinding* finding) = nullptr;
};

struct CommandLimits {
  ArmCommandLimits arm[HAL_ARM_COUNT];
  CollisionMonitor collision;
  // The plausibility check (core/safety/plausibility.h), last, on what would go out; nullptr: none.
  PlausibilityCheck* plausibility = nullptr;
};

enum SafetyFinding : uint32_t {
  kSafetyRefusedNonFinite = 1u << 0,  // a command value was not finite: frame refused
  kSafetyRefusedCollision = 1u << 1,  // the collision monitor refused the frame
  kSafetyClampedEffort = 1u << 2,
  kSafetyClampedVelocity = 1u << 3,
  kSafetyClampedPosition = 1u << 4,
  kSafetyClampedDepth = 1u << 5,      // an insertion set-point raised to the remote-centre floor
  kSafetyScaledCollision = 1u << 6,   // the collision monitor scaled the PSMs' commands to its margin
  kSafetyRefusedImplausible = 1u << 7,  // the plausibility check refused the frame (a predicted motion past a limit)
};
constexpr uint32_t kSafetyRefusals = kSafetyRefusedNonFinite | kSafetyRefusedCollision | kSafetyRefusedImplausible;

struct SafetyReport {
  uint32_t findings = 0;   // SafetyFinding bits of this frame
  int arm = -1;            // the first arm with a finding (hal_arm), -1 none
  int axis = -1;           // its axis, -1 for a whole-frame refusal
  CollisionFinding collision;  // the collision monitor's (limit_frame), when it scaled or refused
  PlausibilityFinding plausibility;  // the plausibility check's, when it refused
  bool refused() const { return (findings & kSafetyRefusals) != 0; }
};

// The limits of one arm from its model (joint range, velocity, effort); no floor.
ArmCommandLimits arm_command_limits(const RobotModel& model);

// Checks `out` against `limits` and the measurement `in`; clamps in place, or replaces the whole
// frame with the safe state when refused.
SafetyReport command_safety_check(const CommandLimits& limits, const hal_input_frame& in, hal_output_frame& out);

// "arm 2 axis 3: effort clamped" style text of a report, for faults and logs.
void describe_safety_report(const SafetyReport& report, char* text, int size);

}  // namespace suture
