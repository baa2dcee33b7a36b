#include "core/stitch/needle_grasp.h"

#include <cmath>

namespace suture {

Pose needle_tip_in_needle(double radius_m) {
  Pose tip;
  tip.R.col(0) = Vec3(0.0, 0.0, -1.0);
  tip.R.col(1) = Vec3(0.0, 1.0, 0.0);
  tip.R.col(2) = Vec3(1.0, 0.0, 0.0);
  tip.p = Vec3(radius_m, 0.0, 0.0);
  return tip;
}

void update_needle_grasp(NeedleGrasp& g) {
  const double a = g.grasp_angle_rad;
  const Vec3 point = g.radius_m * Vec3(std::cos(a), 0.0, std::sin(a));
  const Vec3 travel(std::sin(a), 0.0, -std::cos(a));
  const Vec3 jaw_z = -Vec3(std::cos(a), 0.0, std::sin(a));
  const Vec3 jaw_x = -travel;
  Pose tip_in_needle;
  tip_in_needle.R.col(0) = jaw_x;
  tip_in_needle.R.col(1) = jaw_z.cross(jaw_x);
  tip_in_needle.R.col(2) = jaw_z;
  tip_in_needle.p = point - g.wire_offset_along_jaw_m * jaw_z;
  g.needle_in_tip = tip_in_needle.inverse();
}

}  // namespace suture
