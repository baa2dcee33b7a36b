#include "core/safety/collision_bounds.h"

#include <algorithm>
#include <cmath>

namespace suture {
namespace {

double clamp01(double x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); }

}  // namespace

DistanceBounds segment_segment_distance_bounds(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  constexpr double kPointSquared = 1e-18;  // m^2: a segment shorter than a nanometre is a point
  const Vec3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  bool exact = true;
  if (a <= kPointSquared && e <= kPointSquared) {
    s = t = 0.0;
  } else if (a <= kPointSquared) {
    t = clamp01(f / e);
  } else {
    const double c = d1.dot(r);
    if (e <= kPointSquared) {
      s = clamp01(-c / a);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;  // a e sin^2 of the angle between them
      if (denom > 1e-12 * a * e) {
        s = clamp01((b * f - c * e) / denom);
        t = (b * s + f) / e;
        if (t < 0.0) {
          t = 0.0;
          s = clamp01(-c / a);
        } else if (t > 1.0) {
          t = 1.0;
          s = clamp01((b - c) / a);
        }
      } else {
        exact = false;  // near parallel: the points below are two points of the segments, no more
        t = clamp01(f / e);
        s = clamp01(d1.dot(p2 + t * d2 - p1) / a);
      }
    }
  }
  const double distance = ((p1 + s * d1) - (p2 + t * d2)).norm();
  return DistanceBounds{exact ? distance : 0.0, distance};
}

double point_box_signed_distance(const Vec3& local, const Vec3& h) {
  const Vec3 excess = local.cwiseAbs() - h;
  const double outside = excess.cwiseMax(0.0).norm();
  return outside > 0.0 ? outside : excess.maxCoeff();
}

DistanceBounds segment_box_distance_bounds(const Vec3& start, const Vec3& end, const Vec3& center,
                                           const Mat3& rotation, const Vec3& h) {
  const Vec3 a = rotation.transpose() * (start - center);
  const Vec3 b = rotation.transpose() * (end - center);
  Vec3 gap;
  for (int k = 0; k < 3; ++k) {
    const double lo = std::min(a[k], b[k]), hi = std::max(a[k], b[k]);
    gap[k] = std::max({0.0, lo - h[k], -h[k] - hi});
  }
  const double upper = std::min({point_box_signed_distance(a, h), point_box_signed_distance(b, h),
                                 point_box_signed_distance(0.5 * (a + b), h)});
  // Overlapping intervals on every axis: the segment may be inside, and its signed distance is
  // bounded below by nothing this gives.
  const double lower = gap.norm();
  return DistanceBounds{lower > 0.0 ? lower : -INFINITY, upper};
}

}  // namespace suture
