// The stitch frame of Sec. III-A, from the two touched points and the finger directions there.
//
//   x_s = (x_i - x_e) / |x_i - x_e|          insertion point minus extraction point
//   y_s = x_s x (r_fi + r_fe), normalised    r_f: finger direction, pointing into the tissue
//   z_s = x_s x y_s                          = -(r_fi + r_fe) when that sum is orthogonal to x_s:
//                                              z_s points out of the tissue
//   origin: the centre of the circle of the needle radius r through x_i and x_e in the x_s-z_s
//           plane, on the +z_s side (outside the tissue), so the chord lies at z = -r cos(beta_b/2)
//           and the needle dips r (1 - cos(beta_b/2)) below the surface, the bite the surgeon
//           marked. The other centre (inside the tissue) would make the needle bulge out.
//   base angle beta_b: d = |x_i - x_e| = 2 r sin(beta_b / 2)
#pragma once

#include "core/model/model.h"

namespace suture {

struct StitchSelection {
  Vec3 insertion_point;    // x_i, where the fingers touched first (world or PSM base frame)
  Vec3 extraction_point;   // x_e
  Vec3 insertion_finger;   // r_fi, unit, pointing into the tissue
  Vec3 extraction_finger;  // r_fe
};

enum class StitchRejection : uint8_t {
  kNone = 0,
  kCoincidentPoints,   // |x_i - x_e| below min_chord
  kTooFarApart,        // |x_i - x_e| > 2 r: no circle of the needle passes through both
  kParallelNormals,    // r_fi + r_fe parallel to x_s (or zero): y_s is undefined
};

const char* stitch_rejection_text(StitchRejection reason);

struct StitchFrame {
  Pose frame;              // stitch frame in the selection's frame: R = [x_s y_s z_s], p = centre
  double radius = 0.0;     // r, m
  double base_angle = 0.0; // beta_b, rad
  Vec3 insertion_point;
  Vec3 extraction_point;
};

struct StitchLimits {
  double needle_radius_m = 0.00875;  // GL-222: 17.5 mm external diameter
  double min_chord_m = 0.001;
  double min_normal_sine = 0.2;      // |x_s x n| / |n| below this: parallel normals
};

// Returns kNone and fills *frame, or the reason the selection is refused (*frame untouched).
StitchRejection make_stitch_frame(const StitchSelection& selection, const StitchLimits& limits, StitchFrame* frame);

}  // namespace suture
