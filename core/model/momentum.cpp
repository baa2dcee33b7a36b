#include "core/model/momentum.h"

#include "core/model/kinematics.h"
#include "core/model/spatial.h"

namespace suture {

void observer_terms(const RobotModel& model, ModelWorkspace& ws, const JointVector& q, const JointVector& qd,
                    JointVector& momentum, JointVector& coriolis_transpose_qd, JointVector& gravity) {
  forward_kinematics(model, ws, q);
  const int n = model.dof;
  const Vec6 gravity_acceleration = spatial::join(Vec3::Zero(), -model.gravity_base);
  Vec6 v = Vec6::Zero();
  for (int k = 0; k < n; ++k) {
    v += ws.motion_subspace[k] * qd[k];
    ws.velocity[k] = v;
    const spatial::Inertia I = spatial::inertia_in_base(model.body[k], ws.body_pose[k]);
    ws.force[k] = I.apply(v);                         // h_k
    ws.acceleration[k] = I.apply(gravity_acceleration);  // the body's weight as a spatial force
  }
  momentum.resize(n);
  coriolis_transpose_qd.resize(n);
  gravity.resize(n);
  Vec6 H = Vec6::Zero(), W = Vec6::Zero();
  for (int j = n - 1; j >= 0; --j) {
    H += ws.force[j];
    W += ws.acceleration[j];
    const Vec6& S = ws.motion_subspace[j];
    momentum[j] = S.dot(H);
    coriolis_transpose_qd[j] = spatial::cross_motion(ws.velocity[j], S).dot(H);
    gravity[j] = S.dot(W);
  }
}

}  // namespace suture
