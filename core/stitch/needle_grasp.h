// The needle as the controller believes it sits in a jaw: the circular needle's frame has its
// origin at the circle centre and the arc in its x-z plane with the tip at r (1, 0, 0); a
// positive turn about +y drives it forward, so the tip travels along -z there. The tip frame:
// x the direction of travel, y the circle normal, z radially outward (the convention of
// core/stitch/needle_path.h and of the simulated world).
#pragma once

#include "core/model/model.h"

namespace suture {

struct NeedleGrasp {
  double radius_m = 0.00875;            // GL-222
  double grasp_angle_rad = 2.4;         // grasped this far along the arc from the tip
  double wire_offset_along_jaw_m = -0.002;  // the wire's position along the jaw's +z from the tip frame origin
  Pose needle_in_tip;                   // derived: the needle frame in the jaw's tip frame
};

// Fills needle_in_tip from the other fields: the jaw points at the circle centre and its hinge
// axis (tip x) lies along the wire towards the tail.
void update_needle_grasp(NeedleGrasp& grasp);

// The needle-tip frame in the needle frame.
Pose needle_tip_in_needle(double radius_m);

// The needle tip frame in the world for a jaw tip pose.
inline Pose needle_tip_world(const NeedleGrasp& grasp, const Pose& jaw_tip) {
  return jaw_tip * grasp.needle_in_tip * needle_tip_in_needle(grasp.radius_m);
}

}  // namespace suture
