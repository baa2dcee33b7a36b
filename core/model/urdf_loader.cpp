#include "core/model/urdf_loader.h"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Geometry>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string>

namespace suture {
namespace {

// urdfdom reports parse problems through console_bridge; keep the first error for our message.
class CapturingOutput : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR && first_error.empty()) first_error = text;
  }
  std::string first_error;
};

class Loader {
 public:
  Loader(const char* path, RobotModel* model, LoadError* error) : path_(path), model_(model), error_(error) {}

  bool fail(const char* fmt, ...) __attribute__((format(printf, 2, 3))) {
    char detail[400];
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(detail, sizeof detail, fmt, args);
    va_end(args);
    std::snprintf(error_->message, sizeof error_->message, "%s: %s", path_, detail);
    return false;
  }

  bool run() {
    std::FILE* f = std::fopen(path_, "r");
    if (!f) return fail("cannot open URDF: %s", std::strerror(errno));
    std::fclose(f);

    CapturingOutput capture;
    console_bridge::useOutputHandler(&capture);
    urdf::ModelInterfaceSharedPtr urdf_model;
    try {
      urdf_model = urdf::parseURDFFile(path_);
    } catch (const std::exception& e) {
      capture.first_error = e.what();
    }
    console_bridge::restorePreviousOutputHandler();
    if (!urdf_model) {
      return fail("malformed URDF: %s", capture.first_error.empty() ? "urdfdom could not parse it"
                                                                    : capture.first_error.c_str());
    }

    *model_ = RobotModel{};
    if (!copy_name(model_->name, urdf_model->getName(), "robot")) return false;
    const urdf::LinkConstSharedPtr root = urdf_model->getRoot();
    if (!root) return fail("robot '%s' has no root link", urdf_model->getName().c_str());
    if (!copy_name(model_->base_link, root->name, "link")) return false;

    for (const auto& [name, j] : urdf_model->joints_) {
      if (j->type != urdf::Joint::FIXED && !is_moving(*j)) {
        return fail("joint '%s': unsupported joint type '%s' (revolute, continuous, prismatic and fixed are)",
                    name.c_str(), type_name(j->type));
      }
      if (j->mimic) return fail("joint '%s': mimic joints are not supported", name.c_str());
    }
    const int moving = count_moving(root);
    if (moving == 0) return fail("robot '%s' has no moving joint", urdf_model->getName().c_str());
    if (moving > kMaxJoints) {
      return fail("robot '%s' has %d moving joints; the model's capacity is %d", urdf_model->getName().c_str(),
                  moving, kMaxJoints);
    }
    return visit(root, -1, Pose::identity());
  }

 private:
  static Pose to_pose(const urdf::Pose& p) {
    Pose out;
    const Eigen::Quaterniond q(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z);
    out.R = q.normalized().toRotationMatrix();
    out.p = Vec3(p.position.x, p.position.y, p.position.z);
    return out;
  }

  static bool is_moving(const urdf::Joint& j) {
    return j.type == urdf::Joint::REVOLUTE || j.type == urdf::Joint::CONTINUOUS ||
           j.type == urdf::Joint::PRISMATIC;
  }

  static const char* type_name(int type) {
    switch (type) {
      case urdf::Joint::FLOATING: return "floating";
      case urdf::Joint::PLANAR: return "planar";
      case urdf::Joint::UNKNOWN: return "unknown";
      default: return "unsupported";
    }
  }

  int count_moving(const urdf::LinkConstSharedPtr& link) const {
    int n = 0;
    for (const auto& j : link->child_joints) {
      if (is_moving(*j)) ++n;
      if (const auto child = find_child(link, j)) n += count_moving(child);
    }
    return n;
  }

  static urdf::LinkConstSharedPtr find_child(const urdf::LinkConstSharedPtr& link, const urdf::JointSharedPtr& j) {
    for (const auto& c : link->child_links) {
      if (c->name == j->child_link_name) return c;
    }
    return nullptr;
  }

  bool copy_name(char* dst, const std::string& src, const char* what) {
    if (src.size() >= static_cast<size_t>(kNameLength)) {
      return fail("%s name '%s' is longer than %d characters", what, src.c_str(), kNameLength - 1);
    }
    std::memcpy(dst, src.c_str(), src.size() + 1);
    return true;
  }

  bool add_frame(const std::string& name, int body, const Pose& offset) {
    if (model_->frame_count >= kMaxFrames) {
      return fail("link '%s': more than %d links; the model's frame capacity is %d", name.c_str(), kMaxFrames,
                  kMaxFrames);
    }
    NamedFrame& f = model_->frame[model_->frame_count++];
    f.body = body;
    f.offset = offset;
    return copy_name(f.name, name, "link");
  }

  // Folds a link's <inertial> (placed at `offset` in the body frame) into the body's inertia.
  void fold_inertia(int body, const urdf::Inertial& in, const Pose& offset) {
    BodyInertia& b = model_->body[body];
    const Pose com_pose = offset * to_pose(in.origin);
    Mat3 I_local;
    I_local << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const Mat3 I_new = com_pose.R * I_local * com_pose.R.transpose();
    const double m = b.mass + in.mass;
    if (m <= 0.0) return;
    const Vec3 c = (b.mass * b.com + in.mass * com_pose.p) / m;
    auto shifted = [&](double mass, const Vec3& at) {
      const Vec3 d = at - c;
      return Mat3(mass * (d.squaredNorm() * Mat3::Identity() - d * d.transpose()));
    };
    b.inertia_about_com = b.inertia_about_com + shifted(b.mass, b.com) + I_new + shifted(in.mass, com_pose.p);
    b.com = c;
    b.mass = m;
  }

  bool visit(const urdf::LinkConstSharedPtr& link, int body, const Pose& offset_in_body) {
    if (!add_frame(link->name, body, offset_in_body)) return false;

    // Serial chains only: at most one child subtree may contain moving joints.
    const urdf::Joint* chain_joint = nullptr;
    for (const auto& j : link->child_joints) {
      const auto child = find_child(link, j);
      const bool carries_motion = is_moving(*j) || (child && count_moving(child) > 0);
      if (!carries_motion) continue;
      if (chain_joint) {
        return fail("link '%s' branches into joints '%s' and '%s'; only serial chains are supported",
                    link->name.c_str(), chain_joint->name.c_str(), j->name.c_str());
      }
      chain_joint = j.get();
    }

    for (const auto& j : link->child_joints) {
      const auto child = find_child(link, j);
      if (!child) return fail("joint '%s': child link '%s' not found", j->name.c_str(), j->child_link_name.c_str());
      const Pose child_offset = offset_in_body * to_pose(j->parent_to_joint_origin_transform);

      if (j->type == urdf::Joint::FIXED) {
        if (child->inertial && body >= 0) fold_inertia(body, *child->inertial, child_offset);
        if (!visit(child, body, child_offset)) return false;
        continue;
      }
      const int index = model_->dof++;
      if (!copy_name(model_->joint_name[index], j->name, "joint")) return false;
      model_->type[index] = j->type == urdf::Joint::PRISMATIC ? JointType::kPrismatic : JointType::kRevolute;
      model_->joint_origin[index] = child_offset;
      const Vec3 axis(j->axis.x, j->axis.y, j->axis.z);
      if (axis.norm() < 1e-9) return fail("joint '%s': <axis> is the zero vector", j->name.c_str());
      model_->axis[index] = axis.normalized();

      const bool unbounded = j->type == urdf::Joint::CONTINUOUS;
      model_->position_min[index] = unbounded || !j->limits ? -INFINITY : j->limits->lower;
      model_->position_max[index] = unbounded || !j->limits ? INFINITY : j->limits->upper;
      model_->velocity_max[index] = j->limits && j->limits->velocity > 0 ? j->limits->velocity : INFINITY;
      model_->effort_max[index] = j->limits && j->limits->effort > 0 ? j->limits->effort : INFINITY;
      if (j->dynamics) {
        model_->damping[index] = j->dynamics->damping;
        model_->friction[index] = j->dynamics->friction;
      }
      if (!child->inertial) {
        return fail("link '%s' (moved by joint '%s') has no <inertial>", child->name.c_str(), j->name.c_str());
      }
      if (!(child->inertial->mass > 0.0)) {
        return fail("link '%s': <mass value> must be positive, got %g", child->name.c_str(), child->inertial->mass);
      }
      fold_inertia(index, *child->inertial, Pose::identity());
      if (!visit(child, index, Pose::identity())) return false;
    }
    return true;
  }

  const char* path_;
  RobotModel* model_;
  LoadError* error_;
};

}  // namespace

bool load_urdf(const char* path, RobotModel* model, LoadError* error) {
  try {
    return Loader(path, model, error).run();
  } catch (const std::exception& e) {
    std::snprintf(error->message, sizeof error->message, "%s: %s", path, e.what());
    return false;
  }
}

}  // namespace suture
