// Closed-form bounds on the distances the collision monitor's narrow phase decides (libccd MPR,
// core/safety/collision_monitor.h), so that it is asked only where they cannot decide:
//   two segments: their distance (Ericson, Real-Time Collision Detection, 5.1.9), exact to
//     rounding, except when they are parallel within about 1e-6 rad, where the distance of the
//     two points found is only an upper bound (the lower is then 0);
//   a segment and an oriented box (signed: negative inside): lower, the distance of the
//     segment's bounding box in the box's axes from the box (-infinity when they overlap) (for points x of the segment and y of the box every coordinate
//     differs by at least the gap of the two intervals, so |x - y| is at least the gaps' norm);
//     upper, the least signed distance (negative inside) of the segment's ends and middle to
//     the box, since the segment's signed distance is its least over its points.
// No allocation.
#pragma once

#include "core/model/model.h"

namespace suture {

struct DistanceBounds {
  double lower = 0.0;
  double upper = 0.0;
};

DistanceBounds segment_segment_distance_bounds(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2);

// The box: centre, axes the columns of rotation, half sizes.
DistanceBounds segment_box_distance_bounds(const Vec3& start, const Vec3& end, const Vec3& center,
                                           const Mat3& rotation, const Vec3& half_extents);

// The signed distance of a point to the box (negative inside: minus the depth below the nearest face).
double point_box_signed_distance(const Vec3& point_in_box_axes, const Vec3& half_extents);

}  // namespace suture
