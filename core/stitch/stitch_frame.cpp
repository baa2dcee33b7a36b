#include "core/stitch/stitch_frame.h"

#include <cmath>

namespace suture {

const char* stitch_rejection_text(StitchRejection reason) {
  switch (reason) {
    case StitchRejection::kNone: return "accepted";
    case StitchRejection::kCoincidentPoints: return "insertion and extraction points coincide";
    case StitchRejection::kTooFarApart: return "points farther apart than the needle diameter";
    case StitchRejection::kParallelNormals: return "finger directions parallel to the stitch line";
  }
  return "unknown";
}

StitchRejection make_stitch_frame(const StitchSelection& s, const StitchLimits& limits, StitchFrame* out) {
  const Vec3 chord = s.insertion_point - s.extraction_point;
  const double d = chord.norm();
  const double r = limits.needle_radius_m;
  if (d < limits.min_chord_m) return StitchRejection::kCoincidentPoints;
  if (d > 2.0 * r) return StitchRejection::kTooFarApart;
  const Vec3 x_s = chord / d;
  const Vec3 n = s.insertion_finger + s.extraction_finger;
  const Vec3 y_unnormalised = x_s.cross(n);
  if (n.norm() < 1e-9 || y_unnormalised.norm() < limits.min_normal_sine * n.norm()) {
    return StitchRejection::kParallelNormals;
  }
  const Vec3 y_s = y_unnormalised.normalized();
  const Vec3 z_s = x_s.cross(y_s);
  const double half_base = std::asin(d / (2.0 * r));
  out->frame.R.col(0) = x_s;
  out->frame.R.col(1) = y_s;
  out->frame.R.col(2) = z_s;
  out->frame.p = 0.5 * (s.insertion_point + s.extraction_point) + z_s * (r * std::cos(half_base));
  out->radius = r;
  out->base_angle = 2.0 * half_base;
  out->insertion_point = s.insertion_point;
  out->extraction_point = s.extraction_point;
  return StitchRejection::kNone;
}

}  // namespace suture
