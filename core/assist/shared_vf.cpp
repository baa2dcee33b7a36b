#include "core/assist/shared_vf.h"

#include "core/assist/twist_math.h"

namespace suture {

namespace {

double tip_sigma(const SharedVfParams& params, const StitchPlan& plan, const PairState& state, double previous) {
  const Vec3 in_stitch = plan.frame.R.transpose() * (state.needle_tip.p - plan.frame.p);
  return closest_sigma(plan.path, in_stitch, previous, params.centre_radius);
}

}  // namespace

void shared_vf_reset(SharedVfMemory* memory) { *memory = SharedVfMemory{}; }

void shared_vf_engage(const SharedVfParams& params, const StitchPlan& plan, const PairState& state, SharedVfMemory* memory) {
  memory->sigma_bar = tip_sigma(params, plan, state, memory->sigma_bar);
  memory->filter.gain = params.filter_gain;
  memory->filter.reset(memory->sigma_bar);
  memory->master_reference = state.master;
  memory->master_at_engage = state.master;
  memory->needle_tip_at_engage = state.needle_tip;
  memory->jaw_hold = state.jaw;
}

PairCommand shared_vf_step(const SharedVfParams& params, const StitchPlan& plan, const PairState& state, SharedVfMemory* memory) {
  PairCommand cmd;
  cmd.jaw_target = memory->jaw_hold;
  const Mat3& R = state.master_to_slave;
  const double s = params.scale;

  // Eq. (5) and the filter.
  memory->sigma_bar = tip_sigma(params, plan, state, memory->sigma_bar);
  const double sigma_previous = memory->filter.value;
  memory->filter.gain = params.filter_gain;
  const double sigma_f = memory->filter.update(memory->sigma_bar);
  const double rate = state.dt > 0.0 ? (sigma_f - sigma_previous) / state.dt : 0.0;
  cmd.sigma = sigma_f;
  cmd.sigma_rate = rate;
  cmd.finished = sigma_f >= params.finish_sigma;

  // Eqs. (6) and (10) read with the needle tip, not the tool tip, as the point the master moves.
  // The master reference follows the tip path scaled by 1/s; the slave turns about the needle
  // tip with the path's angular velocity while the master translates the tip. Turning about the
  // tool tip instead would swing the needle tip and feed back into sigma_bar (with the grasp more
  // than 90 deg from the tip the loop gain exceeds one and sigma runs away).
  const Vec6 tip = rotate_twist(plan.frame.R, plan.path.tip_twist(sigma_f, rate));
  Vec6 v_md;
  v_md.head<3>() = R.transpose() * tip.head<3>() / s;
  v_md.tail<3>() = R.transpose() * tip.tail<3>();
  memory->master_reference = integrate_pose(memory->master_reference, v_md, state.dt);
  cmd.master_reference = memory->master_reference;
  cmd.master_reference_twist = v_md;
  cmd.fixture_stiffness = state.fixture_stiffness;

  const Vec3 p_ref = memory->needle_tip_at_engage.p + s * (R * (state.master.p - memory->master_at_engage.p));
  const Vec3 p_error = p_ref - state.needle_tip.p;
  const Mat3 R_planned = plan.frame.R * plan.path.tip_pose(sigma_f).R;
  const Vec3 r_error = rotation_error(R_planned, state.needle_tip.R);
  cmd.tracking_error = p_error.norm();
  cmd.tracking_error_angle = r_error.norm();
  Vec6 needle_twist;
  needle_twist.head<3>() = s * (R * state.master_twist.head<3>()) + params.position_gain * p_error;
  needle_twist.tail<3>() = tip.tail<3>() + params.orientation_gain * r_error;
  cmd.slave_twist = transfer_twist(needle_twist, state.needle_tip.p, state.slave_tip.p);
  return cmd;
}

}  // namespace suture
