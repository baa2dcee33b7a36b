#include "core/assist/supervised.h"

#include "core/assist/twist_math.h"

namespace suture {

namespace {

constexpr double kTimeEpsilon = 1e-9;  // s: the end of the law despite the summed periods
constexpr double kSigmaEpsilon = 1e-12;

double clamp01(double x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); }

}  // namespace

void path_following_twist(const StitchPlan& plan, const PairState& state, double sigma_now, double sigma_next,
                          double position_gain, double orientation_gain, PairCommand* cmd) {
  const double rate = state.dt > 0.0 ? (sigma_next - sigma_now) / state.dt : 0.0;
  // Planned tip twist at sigma_now, stitch frame -> world.
  const Vec6 planned = rotate_twist(plan.frame.R, plan.path.tip_twist(sigma_now, rate));
  const Pose planned_pose = plan.frame * plan.path.tip_pose(sigma_now);
  const Vec6 error = pose_error(planned_pose, state.needle_tip);
  cmd->tracking_error = error.head<3>().norm();
  cmd->tracking_error_angle = error.tail<3>().norm();
  Vec6 tip;
  tip.head<3>() = planned.head<3>() + position_gain * error.head<3>();
  tip.tail<3>() = planned.tail<3>() + orientation_gain * error.tail<3>();
  cmd->slave_twist = transfer_twist(tip, state.needle_tip.p, state.slave_tip.p);
  cmd->sigma = sigma_next;
  cmd->sigma_rate = rate;
}

void supervised_reset(SupervisedMemory* memory) { *memory = SupervisedMemory{}; }

void supervised_engage(const SupervisedParams& params, const PairState& state, SupervisedMemory* memory) {
  memory->sigma = clamp01(memory->sigma);
  memory->segment_start = memory->sigma;
  memory->segment_time = 0.0;
  // sigma = start + D u(t), u a unit trapezoid with limits v / D, a / D: sigma's own rate and
  // acceleration stay within the configured limits, and D = 1 gives the configured law.
  const double remaining = 1.0 - memory->sigma;
  memory->segment_law = params.law;
  if (remaining > kSigmaEpsilon) {
    memory->segment_law.velocity_max = params.law.velocity_max / remaining;
    memory->segment_law.acceleration_max = params.law.acceleration_max / remaining;
  }
  memory->master_at_engage = state.master;
  memory->jaw_hold = state.jaw;
}

PairCommand supervised_step(const SupervisedParams& params, const StitchPlan& plan, const PairState& state, SupervisedMemory* memory) {
  PairCommand cmd;
  cmd.master_reference = memory->master_at_engage;
  cmd.master_reference_twist = Vec6::Zero();
  cmd.fixture_stiffness = state.fixture_stiffness;
  cmd.jaw_target = memory->jaw_hold;
  cmd.jaw_rate = 0.0;

  const double remaining = 1.0 - memory->segment_start;
  double sigma_next = 1.0;
  if (remaining > kSigmaEpsilon) {
    memory->segment_time += state.dt;
    const double duration = memory->segment_law.duration();
    double u = 1.0, u_rate, u_acc;
    if (memory->segment_time < duration - kTimeEpsilon) {
      memory->segment_law.evaluate(memory->segment_time, &u, &u_rate, &u_acc);
    }
    sigma_next = clamp01(memory->segment_start + remaining * u);
  }
  path_following_twist(plan, state, memory->sigma, sigma_next, params.position_gain, params.orientation_gain, &cmd);
  memory->sigma = sigma_next;
  cmd.finished = sigma_next >= 1.0;
  return cmd;
}

}  // namespace suture
