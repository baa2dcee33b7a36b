#include "core/assist/assist_setup.h"

#include <cstdio>

#include "core/model/inverse_kinematics.h"

namespace suture {

NeedlePath insertion_path(const AssistSettings& settings, const StitchFrame& stitch) {
  NeedlePath path;
  path.radius = stitch.radius;
  path.base_angle = stitch.base_angle;
  path.insertion_angle = settings.insertion_angle;
  path.extraction_angle = settings.extraction_angle;
  return path;
}

bool insertion_plan_for(const AssistSettings& settings, const StitchSelection& selection, StitchPlan* plan) {
  StitchFrame stitch;
  if (make_stitch_frame(selection, settings.stitch, &stitch) != StitchRejection::kNone) return false;
  plan->frame = stitch.frame;
  plan->path = insertion_path(settings, stitch);
  return true;
}

Pose jaw_pose_for_needle_tip(const NeedleGrasp& grasp, const Pose& needle_tip) {
  return needle_tip * (grasp.needle_in_tip * needle_tip_in_needle(grasp.radius_m)).inverse();
}

bool solve_psm_poses(ArmSet& arms, int psm, const Pose* tip_in_world, int count, JointVector* q, std::string* error) {
  IkSettings ik;
  ik.joints = 6;
  for (int i = 0; i < count; ++i) {
    const Pose target = arms.base_in_world[psm].inverse() * tip_in_world[i];
    const IkResult r = solve_frame_pose(arms.model[psm], arms.workspace[psm], arms.tip_frame[psm], target, ik, *q);
    if (!r.converged) {
      char why[160];
      std::snprintf(why, sizeof why, "%s cannot reach pose %d of %d (IK %.3g m, %.3g rad off)", arm_name(psm), i + 1,
                    count, r.position_error, r.angle_error);
      *error = why;
      return false;
    }
  }
  return true;
}

bool insertion_start_joints(const AssistController& c, ArmSet& arms, const StitchPlan& plan, JointVector* q,
                            std::string* error) {
  const int psm = static_cast<int>(ArmId::kPSM1);
  JointVector guess = JointVector::Zero(arms.model[psm].dof);
  guess[2] = 0.12;  // inserted past the remote centre's safety depth
  // With regrasps every grasp turns the wrist through its share from the same start: the first
  // share's middle is the middle of the wrist's travel. Solved there first to pick the IK's
  // branch; when that start does not converge (a deep bite's start can lie at a joint's edge
  // seen from there), the start pose alone from the guess.
  const double first_share = insertion_segment_sweep(c.settings, plan.path.sweep(), 0.0);
  const NeedlePath first = insertion_segment_path(plan.path, 0.0, first_share);
  const Pose start = jaw_pose_for_needle_tip(c.needle_grasp[0], plan.frame * first.tip_pose(0.0));
  const Pose targets[2] = {jaw_pose_for_needle_tip(c.needle_grasp[0], plan.frame * first.tip_pose(0.5)), start};
  *q = guess;
  if (solve_psm_poses(arms, psm, targets, 2, q, error)) return true;
  const std::string from_the_middle = *error;
  *q = guess;
  if (solve_psm_poses(arms, psm, &start, 1, q, error)) return true;
  *error = from_the_middle + "; from the start alone: " + *error;
  return false;
}

Pose extraction_jaw_in_needle_tip(const NeedleGrasp& grasp, double grasp_angle_rad, double tilt_rad) {
  NeedleGrasp at_angle = grasp;
  at_angle.grasp_angle_rad = grasp_angle_rad;
  update_needle_grasp(at_angle);
  const Pose jaw = (at_angle.needle_in_tip * needle_tip_in_needle(at_angle.radius_m)).inverse();
  const Pose to_wire{Mat3::Identity(), Vec3(0.0, 0.0, at_angle.wire_offset_along_jaw_m)};
  const Pose tilt{Eigen::AngleAxisd(tilt_rad, Vec3::UnitY()).toRotationMatrix(), Vec3::Zero()};
  return jaw * to_wire * tilt * to_wire.inverse();
}

}  // namespace suture
