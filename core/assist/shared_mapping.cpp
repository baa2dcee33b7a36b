#include "core/assist/shared_mapping.h"

#include "core/assist/supervised.h"
#include "core/assist/twist_math.h"

namespace suture {

void shared_mapping_reset(SharedMappingMemory* memory) { *memory = SharedMappingMemory{}; }

void shared_mapping_engage(const SharedMappingParams& /*params*/, const PairState& state, SharedMappingMemory* memory) {
  memory->sigma = memory->sigma < 0.0 ? 0.0 : (memory->sigma > 1.0 ? 1.0 : memory->sigma);
  memory->master_previous = state.master.R;
  memory->master_position_at_engage = state.master.p;
  memory->jaw_hold = state.jaw;
}

PairCommand shared_mapping_step(const SharedMappingParams& params, const StitchPlan& plan, const PairState& state,
                                SharedMappingMemory* memory) {
  PairCommand cmd;
  cmd.jaw_target = memory->jaw_hold;
  cmd.master_reference.p = memory->master_position_at_engage;
  cmd.master_reference.R = state.master.R;  // orientation free: no rotational stiffness anyway
  cmd.master_reference_twist = Vec6::Zero();
  cmd.master_reference_twist.tail<3>() = state.master_twist.tail<3>();
  cmd.fixture_stiffness = state.fixture_stiffness;

  // Eq. (11): the roll about the handle's own axis since the previous tick.
  const Vec3 local = rotation_log(memory->master_previous.transpose() * state.master.R);
  const double axis_norm = params.roll_axis.norm();
  const double roll = axis_norm > 0.0 ? local.dot(params.roll_axis) / axis_norm : 0.0;
  memory->master_previous = state.master.R;
  const double beta = plan.path.sweep();
  double sigma_next = memory->sigma;
  if (beta > 0.0) sigma_next += params.roll_ratio * roll / beta;
  sigma_next = sigma_next < 0.0 ? 0.0 : (sigma_next > 1.0 ? 1.0 : sigma_next);

  path_following_twist(plan, state, memory->sigma, sigma_next, params.position_gain, params.orientation_gain, &cmd);
  memory->sigma = sigma_next;
  cmd.finished = sigma_next >= 1.0;
  return cmd;
}

}  // namespace suture
