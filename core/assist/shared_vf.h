// Shared control with a guidance virtual fixture, eqs. (5)-(10).
//
// Each tick:
//   sigma_bar = closest_sigma(actual needle tip in the stitch frame)            eq. (5)
//               (held within centre_radius of the circle axis)
//   sigma_f   = SigmaFilter(k_f) of sigma_bar, sigma_f_dot = its change / dt
//   v_t       = R_s NeedlePath::tip_twist(sigma_f, sigma_f_dot)                 (world)
//   master reference, eq. (6) by the rigid relation and the scale:
//     omega_e = omega_t, v_e = v_t + omega_e x (p_e - p_t)      (tool tip, actual p_e and p_t)
//     v_md = (1/s) R_m^p^T v_e,  omega_md = R_m^p^T omega_e,    x_md integrated from the master
//                                                               pose at engage
//   fixture: master_reference = x_md, fixture_stiffness = k of the tick (K_vf = diag(k,k,k,0,0,0))
//   slave, eq. (10): position from the master as in telemanipulation
//     v = s R_m^p pdot_m + K_p (p_s0 + s R_m^p (p_m - p_m0) - p_e)
//   and orientation from the path: the needle tip (rigid with the tool tip, so the same angular
//   velocity) turns to the planned tip frame R_s R_t(sigma_f):
//     omega = R_m^p omega_md + K_o log(R_s R_t(sigma_f) R_tip^T)
// Re-engaging takes sigma from the tip again; nothing of the progress needs keeping.
#pragma once

#include "core/assist/paradigm.h"

namespace suture {

void shared_vf_reset(SharedVfMemory* memory);
void shared_vf_engage(const SharedVfParams& params, const StitchPlan& plan, const PairState& state, SharedVfMemory* memory);
PairCommand shared_vf_step(const SharedVfParams& params, const StitchPlan& plan, const PairState& state, SharedVfMemory* memory);

}  // namespace suture
