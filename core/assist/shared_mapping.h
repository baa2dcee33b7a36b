// Shared control with the orientation mapping, eq. (11):
//   sigma_dot = W_m (R_e^m)^T omega_m  read as  sigma_dot = roll_ratio * omega_roll / beta
// omega_roll is the master's angular velocity about its own roll axis (roll_axis in the handle
// frame; W_m = [0 0 1] names the handle's z axis, the default), beta the path's sweep: with
// roll_ratio = 1 a wrist roll of theta turns the needle through theta, i.e. advances sigma by
// theta / beta. The roll is taken from the change of the handle orientation between ticks,
// log(R_prev^T R_now) . roll_axis, the exact discrete integral of (R_e^m)^T omega_m dt, so it does
// not depend on the twist estimate. sigma is clamped to [0, 1] and kept across release /
// re-engage (reset forgets it).
// The slave follows the plan at sigma by eq. (4) as in the supervised paradigm
// (path_following_twist). The master is held in position at its engage position with the
// orientation free: master_reference.p = engage position, fixture_stiffness = k of the tick
// (K_vf = diag(k, k, k, 0, 0, 0)).
#pragma once

#include "core/assist/paradigm.h"

namespace suture {

void shared_mapping_reset(SharedMappingMemory* memory);
void shared_mapping_engage(const SharedMappingParams& params, const PairState& state, SharedMappingMemory* memory);
PairCommand shared_mapping_step(const SharedMappingParams& params, const StitchPlan& plan, const PairState& state,
                                SharedMappingMemory* memory);

}  // namespace suture
