// One arm's forward kinematics at the last joint vector they were asked for. Within a tick the
// PSMs' commanded configuration q_c is placed by the collision monitor, the plausibility check
// predicts its tool tip from the same q_c, and the next tick's slave IK starts from the set-point
// that went out, q_c again: three forward kinematics of one q. Asked through one memo, the
// later ones reuse the first. The reuse is exact: a q equal bit for bit to the memo's gets the
// workspace forward_kinematics left for it, which is what a new pass would write (the pass
// reads only the model and q). Everything else that writes the workspace goes through the memo
// too, or the memo is told (kinematics_memo_forget). No allocation (JointVector has a fixed
// capacity).
#pragma once

#include <cstdint>

#include "core/model/model.h"

namespace suture {

struct KinematicsMemo {
  ModelWorkspace workspace;
  const RobotModel* model = nullptr;  // and the model (valid only)
  JointVector q;               // the joints workspace's kinematics are of (valid only)
  bool valid = false;
  uint64_t computed = 0;       // passes run
  uint64_t reused = 0;         // asks answered from the memo
};

// The workspace with the kinematics of q (forward_kinematics run unless it already holds them).
const ModelWorkspace& kinematics_at(KinematicsMemo& memo, const RobotModel& model, const JointVector& q);

// After something else wrote memo.workspace.
inline void kinematics_memo_forget(KinematicsMemo& memo) { memo.valid = false; }

}  // namespace suture
