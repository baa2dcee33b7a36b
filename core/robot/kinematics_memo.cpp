#include "core/robot/kinematics_memo.h"

#include <cstring>

#include "core/model/kinematics.h"

namespace suture {

const ModelWorkspace& kinematics_at(KinematicsMemo& m, const RobotModel& model, const JointVector& q) {
  // Bit for bit, not ==: -0.0 and 0.0 (or two NaNs) are not taken for one another.
  if (m.valid && m.model == &model && m.q.size() == q.size() &&
      std::memcmp(m.q.data(), q.data(), sizeof(double) * static_cast<size_t>(q.size())) == 0) {
    ++m.reused;
    return m.workspace;
  }
  forward_kinematics(model, m.workspace, q);
  m.model = &model;
  m.q = q;
  m.valid = true;
  ++m.computed;
  return m.workspace;
}

}  // namespace suture
