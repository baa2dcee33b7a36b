#include "core/stitch/needle_path.h"

#include <cmath>

namespace suture {

double NeedlePath::start_angle() const { return 0.5 * base_angle + insertion_angle - M_PI / 2.0; }

Vec3 NeedlePath::tip_position(double sigma) const {
  const double a = tip_angle(sigma);
  return Vec3(radius * std::cos(a), 0.0, radius * std::sin(a));
}

Vec3 NeedlePath::tip_position_derivative(double sigma) const {
  const double a = tip_angle(sigma);
  return sweep() * radius * Vec3(std::sin(a), 0.0, -std::cos(a));
}

Pose NeedlePath::tip_pose(double sigma) const {
  const double phi = M_PI / 2.0 - tip_angle(sigma);
  const double c = std::cos(phi), s = std::sin(phi);
  Pose pose;
  pose.R << c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c;
  pose.p = tip_position(sigma);
  return pose;
}

Vec6 NeedlePath::tip_twist(double sigma, double sigma_rate) const {
  Vec6 twist;
  twist.head<3>() = tip_position_derivative(sigma) * sigma_rate;
  twist.tail<3>() = Vec3(0.0, sweep() * sigma_rate, 0.0);
  return twist;
}

double closest_sigma(const NeedlePath& path, const Vec3& point, double previous, double centre_radius) {
  const double planar = std::hypot(point.x(), point.z());
  if (planar < centre_radius) return previous;
  const double a = std::atan2(point.z(), point.x());
  const double beta = path.sweep();
  // Angle travelled from the start, wrapped into the turn centred on the middle of the arc.
  double travelled = path.start_angle() - a;
  const double centre = 0.5 * beta;
  travelled = centre + std::remainder(travelled - centre, 2.0 * M_PI);
  const double sigma = travelled / beta;
  return sigma < 0.0 ? 0.0 : (sigma > 1.0 ? 1.0 : sigma);
}

}  // namespace suture
