#include "sim_hal/can_emulator/hil_scenarios.h"

#include <cstring>

#include "core/assist/assist_config.h"
#include "core/assist/assist_controller.h"
#include "core/assist/assist_setup.h"
#include "core/robot/arm_set.h"

namespace suture::sim {
namespace {

constexpr int64_t kMs = 1000000;
const char* const kNames[] = {"telemanipulation", "stitch"};

// One gripper closure as a person types a password character: closed 150 ms, open 150 ms.
int64_t squeeze(ScriptedOperator& op, Hand hand, int64_t at) {
  op.set_gripper(hand, 0.0, at);
  op.set_gripper(hand, 0.8, at + 150 * kMs);
  return at + 300 * kMs;
}

bool place_psm1_for_stitch(const Config& config, SimBackend& sim, std::string* error) {
  static ArmSet arms;  // set-up only; large
  static AssistController assist;
  AssistSettings settings;
  if (!load_arm_set(config, &arms, error) || !assist_settings_from(config, &settings, error)) return false;
  settings.insertion_paradigm = ParadigmKind::kSupervised;
  if (!assist_init(assist, &arms, settings, 1.0 / config.loop.rate_hz, error)) return false;
  if (!sim.world()) {
    *error = "the stitch scenario needs /sim/world true";
    return false;
  }
  StitchSelection marks;
  marks.insertion_point = sim.world()->tissue().insertion_mark_world;
  marks.extraction_point = sim.world()->tissue().extraction_mark_world;
  marks.insertion_finger = marks.extraction_finger = Vec3(0.0, 0.0, -1.0);
  StitchPlan plan;
  if (!insertion_plan_for(settings, marks, &plan)) {
    *error = "the phantom's marks make no stitch";
    return false;
  }
  JointVector q;
  if (!insertion_start_joints(assist, arms, plan, &q, error)) return false;
  sim.set_arm_state(HAL_ARM_PSM1, q, JointVector::Zero(q.size()));
  return true;
}

}  // namespace

const char* hil_scenario_name(HilScenario s) {
  const int i = static_cast<int>(s);
  return i >= 0 && i < static_cast<int>(HilScenario::kCount) ? kNames[i] : "?";
}

bool hil_scenario_from_name(const char* name, HilScenario* out) {
  for (int i = 0; i < static_cast<int>(HilScenario::kCount); ++i) {
    if (name && !std::strcmp(name, kNames[i])) {
      *out = static_cast<HilScenario>(i);
      return true;
    }
  }
  return false;
}

int64_t hil_scenario_duration_ns(HilScenario s) { return s == HilScenario::kStitch ? 7600 * kMs : 3000 * kMs; }

bool hil_scenario_prepare(HilScenario scenario, const Config& config, SimBackend& sim, std::string* error) {
  ScriptedOperator& op = sim.scripted_operator();
  op.set_gripper(Hand::kRight, 0.8, 0);
  op.set_gripper(Hand::kLeft, 0.8, 0);
  if (scenario == HilScenario::kTelemanipulation) {
    op.grab_handle(Hand::kRight, HandImpedance(), 0);
    op.press(Pedal::kCoag, 300 * kMs);
    Pose target = sim.arm(HAL_ARM_MTMR).tip_pose_world();
    target.p += Vec3(0.03, -0.02, 0.01);
    op.move_hand_to(Hand::kRight, target, 1.0, 500 * kMs);
    return true;
  }
  if (scenario == HilScenario::kStitch) {
    if (!place_psm1_for_stitch(config, sim, error)) return false;
    int64_t t = 300 * kMs;
    t = squeeze(op, Hand::kRight, t);
    t = squeeze(op, Hand::kLeft, t);
    op.press(Pedal::kCoag, t);
    op.release(Pedal::kCoag, t + 10 * kMs);
    t += 20 * kMs;
    t = squeeze(op, Hand::kRight, t);
    t = squeeze(op, Hand::kRight, t);
    op.press(Pedal::kCoag, t);
    op.release(Pedal::kCoag, 7500 * kMs);
    return true;
  }
  *error = "unknown scenario";
  return false;
}

}  // namespace suture::sim
