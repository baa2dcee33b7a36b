// The scripted operator ("virtual surgeon"): what a person at the console does, as data the
// simulated backend reads each simulation step.
//
// - Console: the six foot pedals and the head sensor (operator present).
// - Grippers: the pinch angle each hand holds on its MTM gripper (the MTM's gripper axis follows
//   it as a first-order lag, see ArmSimParams::prescribed_time_constant_s).
// - Hands: on each MTM handle, a constant wrench (world axes, at the handle frame origin) plus,
//   when the hand grips the handle, a spring-damper pulling the handle toward a target pose that
//   the script moves (minimum-jerk segments), like a hand with a given impedance:
//     f = K_lin (p_target - p) + D_lin (v_target - v)
//     m = K_ang log(R_target R^T) + D_ang (w_target - w)        (world axes)
//
// Every action takes an optional simulated time `at_ns`; kNow (the default) means "at the next
// simulation step or read", which is before anything can observe the robot again. Actions are
// applied in time order, ties in the order they were given. The queue has a fixed capacity;
// scheduling into a full queue returns false and changes nothing. Nothing here allocates.
#pragma once

#include <cstdint>

#include "hal/hal.h"
#include "sim_hal/arm_sim.h"

namespace suture::sim {

enum class Pedal : uint8_t { kCoag, kClutch, kCamera, kCameraMinus, kCameraPlus, kBicoag, kCount };

// The hand on an MTM: index 0 holds MTMR (HAL_ARM_MTMR), index 1 MTML (HAL_ARM_MTML).
enum class Hand : uint8_t { kRight = 0, kLeft = 1 };
constexpr int kHandCount = 2;

// The impedance of the hand gripping the handle. Defaults: a relaxed human grasp.
struct HandImpedance {
  double linear_stiffness = 300.0;   // N/m
  double linear_damping = 30.0;      // N s/m
  double angular_stiffness = 0.3;    // N m/rad
  double angular_damping = 0.015;    // N m s/rad
};

class ScriptedOperator {
 public:
  static constexpr int64_t kNow = INT64_MIN;
  static constexpr int kQueueCapacity = 1024;

  ScriptedOperator();

  // Console.
  bool press(Pedal pedal, int64_t at_ns = kNow);
  bool release(Pedal pedal, int64_t at_ns = kNow);
  bool set_present(bool present, int64_t at_ns = kNow);
  // Gripper pinch angle, rad (clamped to the MTM gripper joint's limits by the arm).
  bool set_gripper(Hand hand, double angle_rad, int64_t at_ns = kNow);
  // A constant wrench of the hand on the handle, world axes at the handle frame origin; replaces
  // the previous one (zero vectors remove it).
  bool apply_hand_wrench(Hand hand, const Vec3& force, const Vec3& torque, int64_t at_ns = kNow);
  // The hand grips the handle where the handle is at that moment (the target = its pose).
  bool grab_handle(Hand hand, const HandImpedance& impedance = HandImpedance(), int64_t at_ns = kNow);
  // The hand grips the handle and holds it at `target` (world).
  bool hold_handle_at(Hand hand, const Pose& target, const HandImpedance& impedance = HandImpedance(),
                      int64_t at_ns = kNow);
  // Moves the hand's target from where it is to `target` (world) in `duration_s`, minimum jerk.
  // The hand must grip the handle (grab_handle or hold_handle_at) by then, else it is ignored.
  bool move_hand_to(Hand hand, const Pose& target, double duration_s, int64_t at_ns = kNow);
  // The hand lets go: no spring, no wrench.
  bool release_handle(Hand hand, int64_t at_ns = kNow);
  // Drops every action not yet applied.
  void clear_schedule();

  // The backend's side. Applies every action due at now_ns; handle_world[h] is the current pose
  // of hand h's handle (needed by grab_handle).
  void advance(int64_t now_ns, const Pose handle_world[kHandCount]);
  hal_console console() const { return console_; }
  double gripper_target(Hand hand) const { return gripper_[static_cast<int>(hand)]; }
  // The hand's load on its handle at now_ns for the handle's pose and twist ([linear; angular])
  // in world, with the spring-damper's gains for the implicit integrator.
  TipLoad hand_load(Hand hand, int64_t now_ns, const Pose& handle, const Vec6& handle_twist) const;

  bool grips(Hand hand) const { return hand_[static_cast<int>(hand)].gripping; }
  // Where the hand wants the handle at now_ns (meaningful while it grips).
  Pose hand_target(Hand hand, int64_t now_ns) const;
  int pending() const { return count_; }

 private:
  enum class ActionType : uint8_t {
    kPedal, kPresent, kGripper, kWrench, kGrab, kHoldAt, kMoveTo, kRelease
  };
  struct Action {
    int64_t at_ns = 0;
    uint64_t order = 0;  // ties keep the order of the calls
    ActionType type = ActionType::kPedal;
    int index = 0;       // pedal or hand
    bool flag = false;
    double value = 0.0;  // gripper angle, move duration
    Vec3 force = Vec3::Zero();
    Vec3 torque = Vec3::Zero();
    Pose pose;
    HandImpedance impedance;
  };
  // A minimum-jerk segment of the hand target between two poses.
  struct TargetSegment {
    Pose from, to;
    int64_t start_ns = 0;
    int64_t duration_ns = 0;
  };
  struct HandState {
    Vec3 force = Vec3::Zero();
    Vec3 torque = Vec3::Zero();
    bool gripping = false;
    HandImpedance impedance;
    TargetSegment target;
  };

  bool schedule(const Action& action);
  void apply(const Action& action, int64_t now_ns, const Pose handle_world[kHandCount]);
  // Target pose and twist of a segment at now_ns.
  static void evaluate(const TargetSegment& segment, int64_t now_ns, Pose* pose, Vec6* twist);

  Action queue_[kQueueCapacity];
  int count_ = 0;
  uint64_t next_order_ = 0;
  hal_console console_{};
  double gripper_[kHandCount] = {0.0, 0.0};
  HandState hand_[kHandCount];
};

const char* pedal_name(Pedal pedal);  // "coag", "clutch", "camera", "camera-", "camera+", "bicoag"

}  // namespace suture::sim
