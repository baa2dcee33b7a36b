// The link frames of one arm for the view: every joint of its URDF (moving and fixed) as a
// parent -> child transform, so `suture view` can publish the whole kinematic tree as
// foxglove.FrameTransforms (Foxglove's and Lichtblick's URDF layer places each link by its
// frame) without the controller's model, which keeps only the moving chain.
//
// Joint values come in the URDF's moving-joint order along the chain from the root (hal/hal.h's
// axis order: what joint_state_t and slave_state_t carry). Start-up only for load_urdf_frames;
// joint_transform allocates nothing.
#pragma once

#include <string>
#include <vector>

#include "core/model/model.h"

namespace suture::app::view {

struct UrdfJointFrame {
  std::string name;
  std::string parent_link;
  std::string child_link;
  Pose origin;              // the joint's <origin>: child frame at q = 0 in the parent link
  Vec3 axis = Vec3::UnitZ();
  enum class Kind { kFixed, kRevolute, kPrismatic } kind = Kind::kFixed;
  int moving_index = -1;    // index into the joint values, -1 for a fixed joint
};

struct UrdfFrames {
  std::string root_link;
  std::vector<UrdfJointFrame> joints;      // parents before children
  std::vector<std::string> moving_joints;  // names, in the joint-value order
};

// false with *error ("PATH: reason") when the file cannot be parsed or has no root link.
bool load_urdf_frames(const std::string& path, UrdfFrames* frames, std::string* error);

// The child link in the parent link for joint value q (ignored for a fixed joint).
Pose joint_transform(const UrdfJointFrame& joint, double q);

}  // namespace suture::app::view
