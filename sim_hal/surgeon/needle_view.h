// What the camera shows of the needle, and what a surgeon reads from it: the needle's circle
// (its centre, plane and radius are visible on a curved needle), where the tip will meet the
// tissue, where it will come out again, and how much turning is left. Computed from the world's
// NeedleState and TissueState only (the surgeon never asks the controller).
#pragma once

#include "core/model/model.h"
#include "sim_hal/world.h"

namespace suture::sim {

struct NeedleCircle {
  Vec3 centre = Vec3::Zero();
  Vec3 axis = Vec3::UnitY();  // turning about it by +angle carries the tip along its travel
  Vec3 tip = Vec3::Zero();
  double radius = 0.0;
  // The point the tip reaches after turning `angle` about the axis.
  Vec3 point_ahead(double angle) const;
};

NeedleCircle seen_circle(const World& world);
// The same circle moved rigidly by `motion` (world), e.g. a candidate motion of the jaw.
NeedleCircle moved(const NeedleCircle& circle, const Pose& motion);

// Where the tip, carried on along its travel in a straight line, meets the surface; false while
// it is not heading into the tissue.
bool predicted_entry(const World& world, Vec3* entry);
// Where the circle, carried on from the tip, next comes up through the surface (the exit), and
// the angle still to turn until the tip is there; false if it never does within one turn.
bool predicted_exit(const NeedleCircle& circle, double surface_z, Vec3* exit, double* angle);
// How far the needle can be pushed straight along `travel` (a unit vector) before its centre is
// too low for it to come out again: a circle whose centre is h above the surface has 2 acos(h / r)
// of its arc under it, so a needle of `arc_rad` can reach through with its tail outside only while
// h > r cos(arc_rad / 2) (the surface itself for a 1/2 circle). 0 when the travel is not downward
// or the centre is already that low.
double straight_depth_allowed_m(const NeedleCircle& circle, const Vec3& travel, double surface_z, double arc_rad);
// How far the needle has turned about its own +y (the direction that drives it forward) from
// pose `from` to pose `to` (world), as the camera shows the needle's orientation.
double needle_turn(const Pose& from, const Pose& to);
// How far the tip has emerged from its exit point, as an angle on the needle's circle.
double emerged_angle(const World& world);
// The turn left until the phase's goal as the surgeon sees it: insertion until the tip has come
// out by `emerge_angle` (to the exit, then out); extraction until the tail is out.
double remaining_turn(const World& world, int pair, double emerge_angle);
// The extraction's last part, drawn straight out (the technique, docs/results.md "The stitch"):
// once the needle's tail in the tissue is at most `straight_tail_m` long, the direction of the
// embedded tail's chord as the camera shows it, from the tail to where the wire leaves the
// tissue (the circle's tangent at the tail's middle); false before that or with no straight part.
bool straight_out_direction(const World& world, double straight_tail_m, Vec3* direction);

}  // namespace suture::sim
