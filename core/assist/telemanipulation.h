// Fully telemanipulation, eq. (3): v_p = [s R_m^p, 0; 0, R_m^p] v_m.
//
// Implemented as an incremental pose coupling so that drift does not accumulate:
//   p_ref = p_s0 + s R_m^p (p_m - p_m0)
//   R_ref = R_m^p R_m (R_m^p R_m0)^T R_s0     (the master's orientation change, mapped, applied
//                                               to the slave's engage orientation)
// and the commanded tool-tip twist servoes the slave to that reference:
//   v = s R_m^p pdot_m + K_p (p_ref - p_s),   omega = R_m^p omega_m + K_o log(R_ref R_s^T)
// i.e. eq. (3) as feed-forward plus a proportional pose correction. The offsets (p_m0, R_m0,
// p_s0, R_s0) are captured when the coupling is established: at engage, and again at each
// clutch release.
//
// Engage alignment: the coupling is refused (PairCommand::aligned = false, slave holds, master
// free) while the angle of (R_m^p R_m H)^T R_s exceeds alignment_tolerance (H = handle_to_tip);
// it is established on the first tick below it.
// Clutch pressed: slave holds, master floats (fixture_stiffness 0); released: re-engage.
// Jaw: target jaw_scale * gripper + jaw_offset, followed at no more than jaw_rate_max; it holds
// while the slave holds.
#pragma once

#include "core/assist/paradigm.h"

namespace suture {

void telemanipulation_reset(TelemanipulationMemory* memory);
void telemanipulation_engage(const TelemanipulationParams& params, const PairState& state, TelemanipulationMemory* memory);
PairCommand telemanipulation_step(const TelemanipulationParams& params, const PairState& state, TelemanipulationMemory* memory);

// The orientation error the engage check measures, rad.
double telemanipulation_alignment_error(const TelemanipulationParams& params, const PairState& state);

}  // namespace suture
