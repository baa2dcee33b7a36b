#include "core/model/momentum.h"

#include "core/model/kinematics.h"
#include "core/model/spatial.h"

namespace suture {

void observer_terms(const RobotModel& model, ModelWorkspace& ws, const JointVector& q, const JointVector& qd,
                    JointVector& momentum, JointVector& coriolis_transpose_qd, JointVector& gravity) {
  forward_kinematics(model, ws, q);
  observer_terms_from_kinematics(model, ws, qd, momentum, coriolis_transpose_qd, gravity);
}

// Forward: body velocities v_k and momenta h_k = I_k v_k. Backward: H_j, the composite inertia of
// bodies j..n-1 (its weight under a0 = (0; -g) is (g x h_c; -m_c g)), and with it M's column j.
void observer_terms_from_kinematics(const RobotModel& model, ModelWorkspace& ws, const JointVector& qd,
                                    JointVector& momentum, JointVector& coriolis_transpose_qd, JointVector& gravity,
                                    JointMatrix* mass) {
  const int n = model.dof;
  Vec3 w = Vec3::Zero(), v0 = Vec3::Zero();  // spatial velocity (angular; linear)
  for (int k = 0; k < n; ++k) {
    spatial::base_inertia(model.body[k], ws.body_pose[k], ws.mass[k], ws.first_moment[k], ws.second_moment[k]);
    const Vec6& S = ws.motion_subspace[k];
    w += S.head<3>() * qd[k];
    v0 += S.tail<3>() * qd[k];
    ws.velocity[k].head<3>() = w;
    ws.velocity[k].tail<3>() = v0;
    Vec3 h_top, h_bottom;
    spatial::apply_inertia(ws.mass[k], ws.first_moment[k], ws.second_moment[k], w, v0, h_top, h_bottom);
    ws.force[k].head<3>() = h_top;
    ws.force[k].tail<3>() = h_bottom;
  }
  momentum.resize(n);
  coriolis_transpose_qd.resize(n);
  gravity.resize(n);
  double* M = nullptr;  // column-major n x n, addressed without Eigen's range checks
  if (mass) {
    mass->resize(n, n);
    M = mass->data();
  }
  const Vec3 g = model.gravity_base;
  Vec3 H_top = Vec3::Zero(), H_bottom = Vec3::Zero();
  double composite_mass = 0.0;
  Vec3 composite_h = Vec3::Zero();
  Mat3 composite_I = Mat3::Zero();
  for (int j = n - 1; j >= 0; --j) {
    H_top += ws.force[j].head<3>();
    H_bottom += ws.force[j].tail<3>();
    composite_mass += ws.mass[j];
    composite_h += ws.first_moment[j];
    const Vec6& S = ws.motion_subspace[j];
    const Vec3 Sw = S.head<3>(), Sv = S.tail<3>();
    const Vec3 vw = ws.velocity[j].head<3>(), vv = ws.velocity[j].tail<3>();
    momentum[j] = Sw.dot(H_top) + Sv.dot(H_bottom);
    // v_j x S_j = (w x Sw; w x Sv + v0 x Sw)
    coriolis_transpose_qd[j] = vw.cross(Sw).dot(H_top) + (vw.cross(Sv) + vv.cross(Sw)).dot(H_bottom);
    gravity[j] = Sw.dot(g.cross(composite_h)) - composite_mass * Sv.dot(g);
    if (M) {
      composite_I += ws.second_moment[j];
      Vec3 F_top, F_bottom;
      spatial::apply_inertia(composite_mass, composite_h, composite_I, Sw, Sv, F_top, F_bottom);
      for (int i = 0; i <= j; ++i) {
        const Vec6& Si = ws.motion_subspace[i];
        const double value = Si.head<3>().dot(F_top) + Si.tail<3>().dot(F_bottom);
        M[j + i * n] = value;
        M[i + j * n] = value;
      }
    }
  }
}

}  // namespace suture
