// Small rigid-body helpers shared by the four paradigms (one implementation for all of them).
//
// Conventions (as in core/model): a twist is [v; omega], omega is the angular velocity and v is
// the velocity of one named point of the body, both expressed in the same (world) axes. A
// rotation error log(R_d R^T) is expressed in world axes, so omega = gain * error turns R
// toward R_d. Nothing here allocates, throws or makes a system call.
#pragma once

#include "core/model/model.h"

namespace suture {

// Rigid-body transfer: the twist of the same body with its linear part taken at point `to`
// instead of `from`: v_to = v_from + omega x (to - from), omega unchanged.
Vec6 transfer_twist(const Vec6& twist, const Vec3& from, const Vec3& to);

// Both halves of a twist rotated by R (expressing a twist given in frame a in frame b, R = R_a^b).
Vec6 rotate_twist(const Mat3& R, const Vec6& twist);

// Rodrigues: exp of the skew matrix of w (rotation by |w| about w / |w|).
Mat3 rotation_exp(const Vec3& w);

// log of a rotation as a rotation vector (angle in [0, pi] times the unit axis).
Vec3 rotation_log(const Mat3& R);

// Angle of a rotation, rad, in [0, pi].
double rotation_angle(const Mat3& R);

// Rotation vector e (world axes) with exp(e) * actual = desired: log(desired * actual^T).
Vec3 rotation_error(const Mat3& desired, const Mat3& actual);

// Pose error as a twist-like vector: [desired.p - actual.p; rotation_error(desired.R, actual.R)].
Vec6 pose_error(const Pose& desired, const Pose& actual);

// One period of a twist held constant: R <- exp(omega dt) R, p <- p + v dt (v is the velocity of
// the pose's origin). First order in the position; exact in the rotation.
Pose integrate_pose(const Pose& pose, const Vec6& twist, double dt);

// Projects R onto the rotations (polar factor by a few Newton steps); guards integrated frames.
Mat3 orthonormalize(const Mat3& R);

// Moves `current` toward `target` by at most max_rate * dt. max_rate <= 0: no limit.
double rate_limit(double current, double target, double max_rate, double dt);

}  // namespace suture
