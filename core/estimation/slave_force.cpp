#include "core/estimation/slave_force.h"

#include <cmath>

namespace suture {

Vec3 fuse_slave_force(const Mat3& shaft, const double trocar_xy[2], const Vec3& observer_force) {
  const double along_shaft = shaft.col(2).dot(observer_force);
  return shaft * Vec3(trocar_xy[0], trocar_xy[1], along_shaft);
}

double out_of_tangent_force(const Mat3& needle_tip, const Vec3& slave_force) {
  const Vec3 local = needle_tip.transpose() * slave_force;
  return std::hypot(local.y(), local.z());
}

}  // namespace suture
