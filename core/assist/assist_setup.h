// Start-up helpers around the assist controller: the plan it will build for a selection, and the
// PSM configuration that puts the believed needle at the start of it (placing the arm before a
// run, in the demo, the study and the tests). Not for the control tick: these allocate nothing
// but iterate an IK to convergence.
#pragma once

#include <string>

#include "core/assist/assist_controller.h"

namespace suture {

// The insertion path of eq. (2) for a stitch frame, with the settings' beta_i and beta_e: the
// one assist_tick plans with.
NeedlePath insertion_path(const AssistSettings& settings, const StitchFrame& stitch);

// The insertion plan the controller builds when `selection` is accepted; false when refused.
bool insertion_plan_for(const AssistSettings& settings, const StitchSelection& selection, StitchPlan* plan);

// The jaw (tool-tip) pose that puts the believed needle tip of `grasp` at `needle_tip` (world).
Pose jaw_pose_for_needle_tip(const NeedleGrasp& grasp, const Pose& needle_tip);

// Joints 0-5 of a PSM reaching each of `count` world tool-tip poses in turn, each solve starting
// from the previous solution (`q`: first guess in, last solution out).
bool solve_psm_poses(ArmSet& arms, int psm, const Pose* tip_in_world, int count, JointVector* q, std::string* error);

// PSM1's joints with the believed needle tip at the start of `plan`: solved at the middle of the
// path first (of the first grasp's share with insertion regrasps), so the wrist is mid-range
// over the sweep one grasp drives; the start pose alone when that does not converge.
bool insertion_start_joints(const AssistController& controller, ArmSet& arms, const StitchPlan& plan, JointVector* q,
                            std::string* error);

// How the extracting jaw takes the emerged needle: `grasp_angle_rad` along the arc from the tip
// (the controller's grasp with that angle), then tilted by `tilt_rad` about the jaw's y axis
// through the point that holds the wire (an oblique grasp keeps the whole extraction sweep
// inside the PSM's wrist range). Returns the jaw pose in the needle-tip frame.
Pose extraction_jaw_in_needle_tip(const NeedleGrasp& grasp, double grasp_angle_rad, double tilt_rad);

}  // namespace suture
