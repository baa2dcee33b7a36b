#include "sim_hal/operator.h"

#include <Eigen/Geometry>

namespace suture::sim {
namespace {

// Rotation vector (axis * angle) of R, angle in [0, pi].
Vec3 rotation_vector(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

uint8_t* pedal_field(hal_console& console, int pedal) {
  switch (static_cast<Pedal>(pedal)) {
    case Pedal::kCoag: return &console.coag;
    case Pedal::kClutch: return &console.clutch;
    case Pedal::kCamera: return &console.camera;
    case Pedal::kCameraMinus: return &console.camera_minus;
    case Pedal::kCameraPlus: return &console.camera_plus;
    case Pedal::kBicoag: return &console.bicoag;
    case Pedal::kCount: break;
  }
  return nullptr;
}

}  // namespace

const char* pedal_name(Pedal pedal) {
  switch (pedal) {
    case Pedal::kCoag: return "coag";
    case Pedal::kClutch: return "clutch";
    case Pedal::kCamera: return "camera";
    case Pedal::kCameraMinus: return "camera-";
    case Pedal::kCameraPlus: return "camera+";
    case Pedal::kBicoag: return "bicoag";
    case Pedal::kCount: break;
  }
  return "?";
}

ScriptedOperator::ScriptedOperator() = default;

// The queue is kept sorted by (at_ns, order) descending, so the next action due is the last one
// and applying it is a pop.
bool ScriptedOperator::schedule(const Action& action) {
  if (count_ >= kQueueCapacity) return false;
  Action entry = action;
  entry.order = next_order_++;
  int position = count_;
  while (position > 0) {
    const Action& before = queue_[position - 1];
    const bool before_is_later = before.at_ns > entry.at_ns || (before.at_ns == entry.at_ns && before.order > entry.order);
    if (before_is_later) break;
    queue_[position] = queue_[position - 1];
    --position;
  }
  queue_[position] = entry;
  ++count_;
  return true;
}

void ScriptedOperator::clear_schedule() { count_ = 0; }

bool ScriptedOperator::press(Pedal pedal, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kPedal;
  a.index = static_cast<int>(pedal);
  a.flag = true;
  return schedule(a);
}

bool ScriptedOperator::release(Pedal pedal, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kPedal;
  a.index = static_cast<int>(pedal);
  a.flag = false;
  return schedule(a);
}

bool ScriptedOperator::set_present(bool present, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kPresent;
  a.flag = present;
  return schedule(a);
}

bool ScriptedOperator::set_gripper(Hand hand, double angle_rad, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kGripper;
  a.index = static_cast<int>(hand);
  a.value = angle_rad;
  return schedule(a);
}

bool ScriptedOperator::apply_hand_wrench(Hand hand, const Vec3& force, const Vec3& torque, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kWrench;
  a.index = static_cast<int>(hand);
  a.force = force;
  a.torque = torque;
  return schedule(a);
}

bool ScriptedOperator::grab_handle(Hand hand, const HandImpedance& impedance, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kGrab;
  a.index = static_cast<int>(hand);
  a.impedance = impedance;
  return schedule(a);
}

bool ScriptedOperator::hold_handle_at(Hand hand, const Pose& target, const HandImpedance& impedance, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kHoldAt;
  a.index = static_cast<int>(hand);
  a.pose = target;
  a.impedance = impedance;
  return schedule(a);
}

bool ScriptedOperator::move_hand_to(Hand hand, const Pose& target, double duration_s, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kMoveTo;
  a.index = static_cast<int>(hand);
  a.pose = target;
  a.value = duration_s;
  return schedule(a);
}

bool ScriptedOperator::release_handle(Hand hand, int64_t at_ns) {
  Action a;
  a.at_ns = at_ns;
  a.type = ActionType::kRelease;
  a.index = static_cast<int>(hand);
  return schedule(a);
}

void ScriptedOperator::advance(int64_t now_ns, const Pose handle_world[kHandCount]) {
  while (count_ > 0 && queue_[count_ - 1].at_ns <= now_ns) {
    --count_;
    apply(queue_[count_], now_ns, handle_world);
  }
}

void ScriptedOperator::apply(const Action& action, int64_t now_ns, const Pose handle_world[kHandCount]) {
  // A scheduled action takes effect at its own time (so a trajectory starts exactly there);
  // an immediate one at the step that applies it.
  const int64_t t = action.at_ns == kNow ? now_ns : action.at_ns;
  HandState* hand = (action.index >= 0 && action.index < kHandCount) ? &hand_[action.index] : nullptr;
  switch (action.type) {
    case ActionType::kPedal:
      if (uint8_t* field = pedal_field(console_, action.index)) *field = action.flag ? 1 : 0;
      break;
    case ActionType::kPresent:
      console_.operator_present = action.flag ? 1 : 0;
      break;
    case ActionType::kGripper:
      if (hand) gripper_[action.index] = action.value;
      break;
    case ActionType::kWrench:
      if (hand) {
        hand->force = action.force;
        hand->torque = action.torque;
      }
      break;
    case ActionType::kGrab:
    case ActionType::kHoldAt:
      if (hand) {
        const Pose& where = action.type == ActionType::kGrab ? handle_world[action.index] : action.pose;
        hand->gripping = true;
        hand->impedance = action.impedance;
        hand->target = TargetSegment{where, where, t, 0};
      }
      break;
    case ActionType::kMoveTo:
      if (hand && hand->gripping) {
        Pose from;
        Vec6 unused;
        evaluate(hand->target, t, &from, &unused);
        const int64_t duration_ns = action.value > 0.0 ? static_cast<int64_t>(action.value * 1e9 + 0.5) : 0;
        hand->target = TargetSegment{from, action.pose, t, duration_ns};
      }
      break;
    case ActionType::kRelease:
      if (hand) {
        hand->gripping = false;
        hand->force.setZero();
        hand->torque.setZero();
      }
      break;
  }
}

void ScriptedOperator::evaluate(const TargetSegment& segment, int64_t now_ns, Pose* pose, Vec6* twist) {
  twist->setZero();
  if (segment.duration_ns <= 0 || now_ns >= segment.start_ns + segment.duration_ns) {
    *pose = segment.to;
    return;
  }
  if (now_ns <= segment.start_ns) {
    *pose = segment.from;
    return;
  }
  const double T = segment.duration_ns * 1e-9;
  const double tau = (now_ns - segment.start_ns) * 1e-9 / T;
  // Minimum jerk: s = 10 tau^3 - 15 tau^4 + 6 tau^5.
  const double tau2 = tau * tau;
  const double s = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2);
  const double s_dot = 30.0 * tau2 * (1.0 - 2.0 * tau + tau2) / T;
  const Vec3 dp = segment.to.p - segment.from.p;
  // The rotation turns about one world axis: the geodesic from `from` to `to`.
  const Eigen::AngleAxisd turn(Mat3(segment.to.R * segment.from.R.transpose()));
  pose->p = segment.from.p + s * dp;
  pose->R = Eigen::AngleAxisd(s * turn.angle(), turn.axis()).toRotationMatrix() * segment.from.R;
  twist->head<3>() = s_dot * dp;
  twist->tail<3>() = s_dot * turn.angle() * turn.axis();
}

Pose ScriptedOperator::hand_target(Hand hand, int64_t now_ns) const {
  Pose pose;
  Vec6 twist;
  evaluate(hand_[static_cast<int>(hand)].target, now_ns, &pose, &twist);
  return pose;
}

TipLoad ScriptedOperator::hand_load(Hand hand, int64_t now_ns, const Pose& handle, const Vec6& handle_twist) const {
  const HandState& h = hand_[static_cast<int>(hand)];
  TipLoad load;
  load.wrench.force = h.force;
  load.wrench.torque = h.torque;
  if (!h.gripping) return load;
  Pose target;
  Vec6 target_twist;
  evaluate(h.target, now_ns, &target, &target_twist);
  const HandImpedance& z = h.impedance;
  load.wrench.force += z.linear_stiffness * (target.p - handle.p) +
                       z.linear_damping * (target_twist.head<3>() - handle_twist.head<3>());
  load.wrench.torque += z.angular_stiffness * rotation_vector(target.R * handle.R.transpose()) +
                        z.angular_damping * (target_twist.tail<3>() - handle_twist.tail<3>());
  load.stiffness.diagonal() << z.linear_stiffness, z.linear_stiffness, z.linear_stiffness, z.angular_stiffness,
      z.angular_stiffness, z.angular_stiffness;
  load.damping.diagonal() << z.linear_damping, z.linear_damping, z.linear_damping, z.angular_damping,
      z.angular_damping, z.angular_damping;
  return load;
}

}  // namespace suture::sim
