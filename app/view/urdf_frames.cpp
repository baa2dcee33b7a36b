#include "app/view/urdf_frames.h"

#include <Eigen/Geometry>
#include <functional>
#include <urdf_parser/urdf_parser.h>

namespace suture::app::view {
namespace {

Pose pose_of(const urdf::Pose& p) {
  Pose out;
  out.p = Vec3(p.position.x, p.position.y, p.position.z);
  out.R = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).normalized().toRotationMatrix();
  return out;
}

}  // namespace

bool load_urdf_frames(const std::string& path, UrdfFrames* frames, std::string* error) {
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDFFile(path);
  if (!model) {
    *error = path + ": not a readable URDF (urdfdom could not parse it)";
    return false;
  }
  urdf::LinkConstSharedPtr root = model->getRoot();
  if (!root) {
    *error = path + ": the URDF has no root link";
    return false;
  }
  UrdfFrames out;
  out.root_link = root->name;
  // Depth first from the root, children in the file's order: the moving joints then come in the
  // chain order the HAL's axes follow (one serial chain, plus fixed frames hanging off it).
  std::function<void(const urdf::Link&)> visit = [&](const urdf::Link& link) {
    for (const urdf::JointSharedPtr& j : link.child_joints) {
      UrdfJointFrame f;
      f.name = j->name;
      f.parent_link = j->parent_link_name;
      f.child_link = j->child_link_name;
      f.origin = pose_of(j->parent_to_joint_origin_transform);
      f.axis = Vec3(j->axis.x, j->axis.y, j->axis.z);
      if (f.axis.norm() > 0.0) f.axis.normalize();
      if (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS) {
        f.kind = UrdfJointFrame::Kind::kRevolute;
      } else if (j->type == urdf::Joint::PRISMATIC) {
        f.kind = UrdfJointFrame::Kind::kPrismatic;
      }
      if (f.kind != UrdfJointFrame::Kind::kFixed) {
        f.moving_index = static_cast<int>(out.moving_joints.size());
        out.moving_joints.push_back(f.name);
      }
      out.joints.push_back(f);
      urdf::LinkConstSharedPtr child = model->getLink(j->child_link_name);
      if (child) visit(*child);
    }
  };
  visit(*root);
  *frames = std::move(out);
  return true;
}

Pose joint_transform(const UrdfJointFrame& joint, double q) {
  Pose motion;
  if (joint.kind == UrdfJointFrame::Kind::kRevolute) {
    motion.R = Eigen::AngleAxisd(q, joint.axis).toRotationMatrix();
  } else if (joint.kind == UrdfJointFrame::Kind::kPrismatic) {
    motion.p = q * joint.axis;
  }
  return joint.origin * motion;
}

}  // namespace suture::app::view
