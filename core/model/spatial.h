// Spatial-vector helpers shared by kinematics.cpp and dynamics.cpp (internal to core/model).
// Spatial vectors are (angular; linear), expressed in base axes at the base origin.
#pragma once

#include "core/model/model.h"

namespace suture::spatial {

inline Vec3 top(const Vec6& v) { return v.head<3>(); }
inline Vec3 bottom(const Vec6& v) { return v.tail<3>(); }

inline Vec6 join(const Vec3& angular, const Vec3& linear) {
  Vec6 out;
  out << angular, linear;
  return out;
}

// Motion cross product v x m.
inline Vec6 cross_motion(const Vec6& v, const Vec6& m) {
  const Vec3 w = top(v), v0 = bottom(v);
  return join(w.cross(top(m)), w.cross(bottom(m)) + v0.cross(top(m)));
}

// Force cross product v x* f.
inline Vec6 cross_force(const Vec6& v, const Vec6& f) {
  const Vec3 w = top(v), v0 = bottom(v);
  return join(w.cross(top(f)) + v0.cross(bottom(f)), w.cross(bottom(f)));
}

// A rigid-body inertia about the base origin: mass m, first moment h = m c, second moment I_o.
struct Inertia {
  double mass = 0.0;
  Vec3 first_moment = Vec3::Zero();
  Mat3 second_moment = Mat3::Zero();

  Vec6 apply(const Vec6& v) const {
    const Vec3 w = top(v), v0 = bottom(v);
    return join(second_moment * w + first_moment.cross(v0), mass * v0 - first_moment.cross(w));
  }
  void add(const Inertia& o) {
    mass += o.mass;
    first_moment += o.first_moment;
    second_moment += o.second_moment;
  }
};

// Inertia of a body given in its own frame, re-expressed about the base origin.
inline Inertia inertia_in_base(const BodyInertia& body, const Pose& pose) {
  Inertia out;
  const Vec3 c = pose * body.com;
  out.mass = body.mass;
  out.first_moment = body.mass * c;
  out.second_moment = pose.R * body.inertia_about_com * pose.R.transpose() +
                      body.mass * (c.squaredNorm() * Mat3::Identity() - c * c.transpose());
  return out;
}

}  // namespace suture::spatial
