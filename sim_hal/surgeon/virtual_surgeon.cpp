#include "sim_hal/surgeon/virtual_surgeon.h"

#include <algorithm>
#include <cmath>

#include "core/assist/twist_math.h"

namespace suture::sim {

namespace {

constexpr int64_t kNsPerS = 1000000000;
constexpr double kSqueezeClosedS = 0.15;
constexpr double kSqueezeOpenS = 0.15;
constexpr double kGripperOpen = 0.8;
// A skilled hand moves an instrument tip at about this speed when positioning it.
constexpr double kSlaveSpeed_mps = 0.010;
constexpr double kTurnSpeed_radps = 0.8;

int64_t ns(double seconds) { return static_cast<int64_t>(std::llround(seconds * kNsPerS)); }
constexpr int arm_of_psm(int psm) { return psm == 0 ? HAL_ARM_PSM1 : HAL_ARM_PSM2; }
constexpr int arm_of_hand(Hand hand) { return hand == Hand::kRight ? HAL_ARM_MTMR : HAL_ARM_MTML; }

Vec3 random_unit(Random& r) {
  Vec3 v(r.normal(0, 1), r.normal(0, 1), r.normal(0, 1));
  return v.norm() > 1e-9 ? Vec3(v.normalized()) : Vec3(Vec3::UnitX());
}

}  // namespace

VirtualSurgeon::VirtualSurgeon(SimBackend* sim, const SubjectParams& subject, const SurgeonMapping& mapping,
                               uint64_t trial_seed)
    : sim_(sim), subject_(subject), mapping_(mapping), random_(subject.seed ^ (trial_seed * 0x9E3779B97F4A7C15ull)) {
  for (int h = 0; h < kHandCount; ++h) {
    tremor_axis_[h] = random_unit(random_);
    tremor_phase_[h] = random_.uniform(0.0, 2.0 * M_PI);
    hand_target_[h] = sim_->arm(arm_of_hand(static_cast<Hand>(h))).tip_pose_world();
  }
}

const Pose& VirtualSurgeon::tool_tip(int psm) const { return sim_->arm(arm_of_psm(psm)).tip_pose_world(); }
const Pose& VirtualSurgeon::handle(Hand hand) const { return sim_->arm(arm_of_hand(hand)).tip_pose_world(); }

void VirtualSurgeon::take_handles() {
  HandImpedance grip;
  grip.linear_stiffness = subject_.hand_stiffness_n_per_m;
  grip.linear_damping = 0.1 * subject_.hand_stiffness_n_per_m;
  grip.angular_stiffness = subject_.hand_angular_stiffness;
  grip.angular_damping = 0.05 * subject_.hand_angular_stiffness;
  ScriptedOperator& op = sim_->scripted_operator();
  for (int h = 0; h < kHandCount; ++h) {
    const Hand hand = static_cast<Hand>(h);
    op.set_gripper(hand, kGripperOpen);
    hand_target_[h] = handle(hand);
    op.hold_handle_at(hand, hand_target_[h], grip);
  }
}

void VirtualSurgeon::relax(Hand hand, double damping_n_s_per_m) {
  HandImpedance relaxed;
  relaxed.linear_stiffness = 0.0;
  relaxed.linear_damping = damping_n_s_per_m;
  relaxed.angular_stiffness = subject_.hand_angular_stiffness;
  relaxed.angular_damping = 0.05 * subject_.hand_angular_stiffness;
  const int h = static_cast<int>(hand);
  hand_target_[h] = handle(hand);
  sim_->scripted_operator().hold_handle_at(hand, hand_target_[h], relaxed);
}

void VirtualSurgeon::firm(Hand hand) {
  push_[static_cast<int>(hand)] = Vec3::Zero();
  HandImpedance grip;
  grip.linear_stiffness = subject_.hand_stiffness_n_per_m;
  grip.linear_damping = 0.1 * subject_.hand_stiffness_n_per_m;
  grip.angular_stiffness = subject_.hand_angular_stiffness;
  grip.angular_damping = 0.05 * subject_.hand_angular_stiffness;
  const int h = static_cast<int>(hand);
  hand_target_[h] = handle(hand);
  sim_->scripted_operator().hold_handle_at(hand, hand_target_[h], grip);
}

int64_t VirtualSurgeon::type_password(const char* password) {
  ScriptedOperator& op = sim_->scripted_operator();
  int64_t t = now() + ns(subject_.reaction_time_s);
  for (const char* c = password; *c; ++c) {
    const Hand hand = *c == 'R' ? Hand::kRight : Hand::kLeft;
    op.set_gripper(hand, 0.0, t);
    t += ns(kSqueezeClosedS / std::sqrt(subject_.speed));
    op.set_gripper(hand, kGripperOpen, t);
    t += ns(kSqueezeOpenS / std::sqrt(subject_.speed));
  }
  return t;
}

void VirtualSurgeon::set_gripper(Hand hand, double angle_rad) { sim_->scripted_operator().set_gripper(hand, angle_rad); }

int64_t VirtualSurgeon::coag(bool down) {
  const int64_t at = now() + ns(subject_.reaction_time_s);
  ScriptedOperator& op = sim_->scripted_operator();
  if (down) op.press(Pedal::kCoag, at);
  else op.release(Pedal::kCoag, at);
  return at;
}

void VirtualSurgeon::move_hand(Hand hand, const Vec3& displacement, const Mat3& rotation, double duration_s) {
  const int h = static_cast<int>(hand);
  Pose target = hand_target_[h];
  target.p += displacement;
  target.R = rotation * target.R;
  hand_target_[h] = target;
  sim_->scripted_operator().move_hand_to(hand, target, std::max(0.05, duration_s / subject_.speed));
}

void VirtualSurgeon::servo_tool(int psm, const Pose& target, double tolerance_m, double tolerance_rad) {
  servo_.active = true;
  servo_.psm = psm;
  servo_.target = target;
  servo_.tolerance_m = tolerance_m;
  servo_.tolerance_rad = tolerance_rad;
  servo_.next_correction_ns = now() + ns(subject_.reaction_time_s);
}

void VirtualSurgeon::apply_hand_wrench(Hand hand) {
  const int h = static_cast<int>(hand);
  const double t = now() * 1e-9;
  const double tremor = subject_.tremor_force_N * std::sin(2.0 * M_PI * subject_.tremor_frequency_hz * t + tremor_phase_[h]);
  sim_->scripted_operator().apply_hand_wrench(hand, push_[h] + tremor * tremor_axis_[h], Vec3::Zero());
}

void VirtualSurgeon::update() {
  for (int h = 0; h < kHandCount; ++h) apply_hand_wrench(static_cast<Hand>(h));
  if (!servo_.active || now() < servo_.next_correction_ns) return;
  const Pose& tip = tool_tip(servo_.psm);
  const Vec3 dp = servo_.target.p - tip.p;
  const Vec3 dr = rotation_log(servo_.target.R * tip.R.transpose());
  if (dp.norm() < servo_.tolerance_m && dr.norm() < servo_.tolerance_rad) {
    servo_.active = false;
    return;
  }
  // What the eye judges of the remaining error is imprecise in proportion to it.
  const double judged = 1.0 + random_.normal(0.0, 0.1);
  const Hand hand = servo_.psm == 0 ? Hand::kRight : Hand::kLeft;
  const double duration = std::max({0.15, dp.norm() / kSlaveSpeed_mps, dr.norm() / kTurnSpeed_radps});
  move_hand(hand, judged * dp / mapping_.scale, rotation_exp(judged * dr), duration);
  servo_.next_correction_ns = now() + ns(std::max(subject_.correction_period_s, duration / subject_.speed));
}

}  // namespace suture::sim
