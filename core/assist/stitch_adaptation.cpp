#include "core/assist/stitch_adaptation.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace suture {

void stitch_adaptation_reset(StitchAdaptation& a) {
  a.correction = Pose::identity();
  a.position_mode = a.params.start_in_position_mode;
  a.pedal_latched = false;
  a.last_pedal = false;
  a.velocity.setZero();
  a.effective_force.setZero();
  a.translation_limited = false;
  a.rotation_limited = false;
  a.toggles = 0;
}

Vec3 stitch_dead_zone(const Vec3& force, double threshold, bool soft) {
  Vec3 out = Vec3::Zero();
  const double rho = std::max(threshold, 0.0);
  for (int i = 0; i < 3; ++i) {
    const double f = force[i];
    if (!std::isfinite(f) || std::fabs(f) < rho) continue;
    out[i] = soft ? f - std::copysign(rho, f) : f;
  }
  return out;
}

Vec3 force_in_stitch_frame(const Pose& stitch_in_world, const Vec3& force_world) {
  return stitch_in_world.R.transpose() * force_world;
}

void stitch_adaptation_step(StitchAdaptation& a, const Vec3& force_stitch, bool camera_pedal, double dt, bool adapt) {
  const StitchAdaptationParams& p = a.params;
  // gamma toggles on the pedal's rising edge.
  if (a.pedal_latched && camera_pedal && !a.last_pedal) {
    a.position_mode = !a.position_mode;
    ++a.toggles;
  }
  a.pedal_latched = true;
  a.last_pedal = camera_pedal;

  a.velocity.setZero();
  a.translation_limited = false;
  a.rotation_limited = false;
  a.effective_force = stitch_dead_zone(force_stitch, p.force_threshold, p.soft_dead_zone);
  if (!adapt || !(dt > 0.0) || !std::isfinite(dt)) return;

  const Vec3& f = a.effective_force;
  if (a.position_mode) {
    // gamma = 1: -W_p f.
    a.velocity.head<3>() = -p.position_step.cwiseProduct(f);
    a.correction.p += a.velocity.head<3>() * dt;
    const double max_t = std::max(p.max_translation, 0.0);
    const double norm = a.correction.p.norm();
    if (norm > max_t) {
      a.correction.p *= (norm > 0.0 ? max_t / norm : 0.0);
      a.translation_limited = true;
    }
  } else {
    // gamma = 0: (gamma - 1) W_o f = -(dPhi1 f_x, 0, dPhi3 f_z).
    a.velocity.tail<3>() = Vec3(-p.rotation_step_x * f.x(), 0.0, -p.rotation_step_z * f.z());
    const Vec3 rotation = a.velocity.tail<3>() * dt;
    const double angle = rotation.norm();
    if (angle > 0.0) {
      const Mat3 step = Eigen::AngleAxisd(angle, rotation / angle).toRotationMatrix();
      a.correction.R = step * a.correction.R;
    }
    // Re-orthonormalise (rounding) and cap the total angle.
    Eigen::Quaterniond qc(a.correction.R);
    qc.normalize();
    Eigen::AngleAxisd total(qc);
    const double max_r = std::max(p.max_rotation, 0.0);
    if (total.angle() > max_r) {
      total.angle() = max_r;
      a.rotation_limited = true;
    }
    a.correction.R = total.toRotationMatrix();
  }
}

Pose stitch_adaptation_apply(const StitchAdaptation& a, const Pose& stitch_in_world) {
  return stitch_in_world * a.correction;
}

}  // namespace suture
