// On-line adaptation of the stitch pose from the master force, eqs. (12)-(13) (Sec. III-B-4).
//
// The adapted stitch frame S^ is held as its pose in the current stitch frame S,
// T_s_shat = {R_c, p_c} (identity: no correction). Its velocity w.r.t. S, in S axes, is
//
//   v_s^s = [ -gamma W_p f ; (gamma - 1) W_o f ]
//   gamma = 1 (position):    p_c-dot = -(dp1 f_x, dp2 f_y, dp3 f_z)        W_p = diag(dp), m/(N s)
//   gamma = 0 (orientation): omega   = -(dPhi1 f_x, 0, dPhi3 f_z)          rad/(N s)
//
// Reading of eq. (13): the printed W_o puts dPhi3 f_z in row 2 (a rotation about y_s), but the
// text says the steps are dPhi = [dPhi1, 0, dPhi3] and the notes read it as rotations about x_s
// and z_s (a rotation about y_s, the normal of the needle plane, would only move the needle
// along its own path, which sigma already does). So row 3 carries dPhi3 f_z: rotation about x_s
// driven by f_x and about z_s driven by f_z. The signs are those of eq. (12): with positive steps
// the frame moves (turns) against the measured force; negative steps reverse a direction.
//
// f is the operator's force f_h (the linear part of the observer's wrench) expressed in S axes
// (force_in_stitch_frame below). Each component with |f_i| < rho_m = 2 N is ignored: zeroed
// (the default, the paper's "element-wise threshold"); with soft_dead_zone the threshold is
// subtracted instead (f_i - sign(f_i) rho_m), which has no jump at the threshold.
//
// Integration each tick: p_c += v dt; R_c = exp([omega dt]x) R_c (omega in S axes, so the frame
// turns about axes parallel to x_s, z_s through its own origin). The total correction is kept
// in a ball: |p_c| <= max_translation, angle(R_c) <= max_rotation (the excess is cut, direction
// kept). The camera pedal toggles gamma on its rising edge (the first step only latches the
// pedal's state). No allocation, no throw, no system call.
#pragma once

#include <cstdint>

#include "core/model/model.h"

namespace suture {

struct StitchAdaptationParams {
  Vec3 position_step = Vec3(1e-3, 1e-3, 1e-3);  // dp = (dp1, dp2, dp3), m/(N s)
  double rotation_step_x = 0.02;                 // dPhi1, rad/(N s)
  double rotation_step_z = 0.02;                 // dPhi3, rad/(N s)
  double force_threshold = 2.0;                  // rho_m, N (element-wise)
  bool soft_dead_zone = false;                   // subtract rho_m instead of zeroing below it
  double max_translation = 0.005;                // m, |p_c|
  double max_rotation = 10.0 * 3.14159265358979323846 / 180.0;  // rad, angle of R_c
  bool start_in_position_mode = true;            // gamma after a reset (1: position)
};

struct StitchAdaptation {
  StitchAdaptationParams params;
  Pose correction;              // T_s_shat: the adapted frame in the current stitch frame
  bool position_mode = true;    // gamma
  bool pedal_latched = false;   // the pedal's state has been seen once since the reset
  bool last_pedal = false;
  Vec6 velocity = Vec6::Zero(); // v_s^s of the last step, [linear; angular], S axes
  Vec3 effective_force = Vec3::Zero();  // f after the dead zone, S axes, N
  bool translation_limited = false;     // the last step hit max_translation
  bool rotation_limited = false;        // the last step hit max_rotation
  uint32_t toggles = 0;                 // gamma toggles since the reset
};

// Identity correction, gamma from params, pedal unlatched.
void stitch_adaptation_reset(StitchAdaptation& adaptation);

// The dead zone applied to each component.
Vec3 stitch_dead_zone(const Vec3& force, double threshold, bool soft);

// f_h (world) in the axes of the stitch frame (given in the world).
Vec3 force_in_stitch_frame(const Pose& stitch_in_world, const Vec3& force_world);

// One period: force in S axes (N), the camera pedal's state, dt (s). adapt = false tracks the
// pedal only (no motion, velocity 0).
void stitch_adaptation_step(StitchAdaptation& adaptation, const Vec3& force_stitch, bool camera_pedal, double dt,
                            bool adapt = true);

// The adapted stitch frame in the world: stitch_in_world * correction.
Pose stitch_adaptation_apply(const StitchAdaptation& adaptation, const Pose& stitch_in_world);

}  // namespace suture
