#include "sim_hal/surgeon/needle_view.h"

#include <algorithm>
#include <cmath>

namespace suture::sim {

Vec3 NeedleCircle::point_ahead(double angle) const {
  return centre + Eigen::AngleAxisd(angle, axis) * (tip - centre);
}

NeedleCircle seen_circle(const World& world) {
  const NeedleState& n = world.needle();
  NeedleCircle c;
  c.centre = n.pose_world.p;
  c.tip = n.tip_world;
  c.radius = world.params().needle.radius_m;
  const Vec3 axis = (n.tip_world - c.centre).cross(n.tip_frame_world.col(0));
  c.axis = axis.norm() > 1e-12 ? Vec3(axis.normalized()) : Vec3(n.tip_frame_world.col(1));
  return c;
}

NeedleCircle moved(const NeedleCircle& circle, const Pose& motion) {
  NeedleCircle c = circle;
  c.centre = motion * circle.centre;
  c.tip = motion * circle.tip;
  c.axis = motion.R * circle.axis;
  return c;
}

bool predicted_entry(const World& world, Vec3* entry) {
  const NeedleState& n = world.needle();
  const Vec3 travel = n.tip_frame_world.col(0);
  const double height = n.tip_world.z() - world.tissue().surface_z_m;
  if (travel.z() > -0.05 || height < -1e-4) return false;
  *entry = n.tip_world + travel * (height / -travel.z());
  return true;
}

bool predicted_exit(const NeedleCircle& circle, double surface_z, Vec3* exit, double* angle) {
  constexpr double kStep = 0.005;
  double previous = circle.tip.z() - surface_z;
  bool been_inside = previous < 0.0;
  for (double a = kStep; a <= 2.0 * M_PI; a += kStep) {
    const Vec3 p = circle.point_ahead(a);
    const double h = p.z() - surface_z;
    if (h < 0.0) been_inside = true;
    if (been_inside && previous < 0.0 && h >= 0.0) {
      const double f = previous / (previous - h);  // linear between the two samples
      *angle = a - kStep + f * kStep;
      *exit = circle.point_ahead(*angle);
      return true;
    }
    previous = h;
  }
  return false;
}

double straight_depth_allowed_m(const NeedleCircle& circle, const Vec3& travel, double surface_z, double arc_rad) {
  const double down = -travel.z();
  const double lowest_centre = surface_z + circle.radius * std::cos(0.5 * arc_rad);
  if (!(down > 1e-9) || circle.centre.z() <= lowest_centre) return 0.0;
  return (circle.centre.z() - lowest_centre) / down;
}

double needle_turn(const Pose& from, const Pose& to) {
  const Mat3 relative = from.R.transpose() * to.R;
  return std::atan2(relative(0, 2), relative(0, 0));
}

double emerged_angle(const World& world) {
  const NeedleState& n = world.needle();
  if (!n.exited) return 0.0;
  const double radius = world.params().needle.radius_m;
  const double chord = (n.tip_world - n.exit_point_world).norm();
  return 2.0 * std::asin(std::min(1.0, chord / (2.0 * radius)));
}

double remaining_turn(const World& world, int pair, double emerge_angle) {
  const NeedleState& n = world.needle();
  if (pair == 1) return std::max(0.0, world.params().needle.arc_rad - n.embedded_from_rad);
  if (n.exited) return std::max(0.0, emerge_angle - emerged_angle(world));
  Vec3 exit;
  double to_exit = 0.0;
  if (!predicted_exit(seen_circle(world), world.tissue().surface_z_m, &exit, &to_exit)) return emerge_angle;
  return to_exit + emerge_angle;
}

bool straight_out_direction(const World& world, double straight_tail_m, Vec3* direction) {
  const NeedleState& n = world.needle();
  if (!(straight_tail_m > 0.0) || !n.exited) return false;
  const double radius = world.params().needle.radius_m, arc = world.params().needle.arc_rad;
  if (radius * (arc - n.embedded_from_rad) > straight_tail_m) return false;
  auto point = [&](double phi) { return Vec3(n.pose_world * Vec3(radius * std::cos(phi), 0.0, radius * std::sin(phi))); };
  const Vec3 chord = point(n.embedded_from_rad) - point(arc);
  // A tail at the exit has no chord left: the way the tail itself travels.
  *direction = chord.norm() > 1e-5 ? Vec3(chord.normalized())
                                   : Vec3(n.pose_world.R * Vec3(std::sin(arc), 0.0, -std::cos(arc)));
  return true;
}

}  // namespace suture::sim
