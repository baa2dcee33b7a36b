// The slave force of Sec. II-A.2 and the out-of-tangent metric of Sec. V-A.
//
// f_s: the trocar sensor's two components orthogonal to the instrument shaft, plus the third
// component, along the shaft, from the PSM's momentum observer (its Cartesian estimate projected
// on the shaft axis). f_nt = || W_f R^T f_s ||: the y_t and z_t components of f_s in the
// needle-tip frame, whose x_t axis is the needle tangent.
#pragma once

#include "core/model/model.h"

namespace suture {

// shaft: the shaft frame in the world (x, y orthogonal to the shaft, z along it);
// trocar_xy: the sensor reading in that frame; observer_force: the observer's force (world).
Vec3 fuse_slave_force(const Mat3& shaft, const double trocar_xy[2], const Vec3& observer_force);

// needle_tip: the needle-tip frame's rotation in the world.
double out_of_tangent_force(const Mat3& needle_tip, const Vec3& slave_force);

}  // namespace suture
