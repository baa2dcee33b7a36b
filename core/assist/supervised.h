// Supervised control, eq. (4): sigma(t) follows a trapezoidal law and the planned needle-tip
// twist v_t^s(sigma(t)) is carried to the slave end effector by the rigid-body relation
//   omega_e = R_s omega_t,   v_e = R_s v_t + omega_e x (p_e - p_t)      (world axes)
// (paper-notes: the rigid relation, not the printed matrix with its mixed frames). p_e is the
// tool tip and p_t the ACTUAL needle tip (PairState), so the tool tip moves as a body rigidly
// holding the needle. A small proportional correction servoes the actual tip toward the planned
// pose: the tip twist is v_t + K_p (p_plan - p_t), omega_t + K_o log(R_plan R_t^T).
//
// Runs while the caller keeps it engaged (coag down). Releasing stops it where it is; the next
// engage continues from the sigma reached, on a fresh trapezoid over the remaining 1 - sigma
// (same velocity and acceleration limits, starting and ending at rest). The master is held at
// its engage position (fixture_stiffness = k of the tick, reference = the engage pose).
#pragma once

#include "core/assist/paradigm.h"

namespace suture {

void supervised_reset(SupervisedMemory* memory);
void supervised_engage(const SupervisedParams& params, const PairState& state, SupervisedMemory* memory);
PairCommand supervised_step(const SupervisedParams& params, const StitchPlan& plan, const PairState& state, SupervisedMemory* memory);

// Eq. (4) with feedback, shared with the orientation-mapping paradigm: the tool-tip twist that
// moves the needle tip along the plan from sigma_now to sigma_next in one period dt, plus the
// correction of the actual tip toward the planned pose at sigma_now. Fills cmd->slave_twist and
// the tracking errors.
void path_following_twist(const StitchPlan& plan, const PairState& state, double sigma_now, double sigma_next,
                          double position_gain, double orientation_gain, PairCommand* cmd);

}  // namespace suture
