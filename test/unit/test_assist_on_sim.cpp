// The assistive controller in the real loop on the simulated HAL with the tissue and the needle:
// passwords typed with the grippers, telemanipulation, a stitch, and a supervised insertion whose
// needle (the simulated one, not the controller's belief) follows the planned circle.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "core/assist/assist_controller.h"
#include "core/config/config.h"
#include "core/loop/control_loop.h"
#include "core/model/inverse_kinematics.h"
#include "core/model/kinematics.h"
#include "sim_hal/sim_backend.h"
#include "test/support/alloc_counter.h"

using namespace suture;

namespace {

constexpr int64_t kMs = 1000000;

struct Rig {
  Config config;
  ArmSet arms;
  AssistController assist;
  ControlLoop loop;
  sim::SimBackend* sim = nullptr;
  hal_backend* handle = nullptr;

  ~Rig() {
    if (handle) sim_hal_methods.close(handle);
  }

  void open(ParadigmKind insertion) {
    ConfigErrors errors;
    ASSERT_TRUE(load_config(SUTURE_SOURCE_DIR "/config/default.json", &config, &errors));
    std::string error;
    ASSERT_TRUE(load_arm_set(config, &arms, &error)) << error;
    sim::SimBackendConfig sim_config = sim::sim_backend_config_from(config);
    sim_config.with_world = true;
    hal_error hal_err{};
    ASSERT_EQ(sim_hal_methods.open(&sim_config, &handle, &hal_err), 0) << hal_err.message;
    sim = sim::sim_backend(handle);
    AssistSettings settings;
    settings.insertion_paradigm = insertion;
    ASSERT_TRUE(assist_init(assist, &arms, settings, 1.0 / config.loop.rate_hz, &error)) << error;
    LoopSettings loop_settings;
    loop_settings.rate_hz = config.loop.rate_hz;
    LoopCallbacks callbacks;
    callbacks.context = &assist;
    callbacks.controller = assist_tick;
    ASSERT_TRUE(loop.start(hal_handle{&sim_hal_methods, handle}, loop_settings, callbacks));
  }

  int64_t now() const { return sim->now_ns(); }
  void run_ms(int ms) { loop.run(static_cast<uint64_t>(ms)); }

  // One gripper squeeze, as a person types a password character.
  void squeeze(sim::Hand hand) {
    sim->scripted_operator().set_gripper(hand, 0.0);
    run_ms(150);
    sim->scripted_operator().set_gripper(hand, 0.8);
    run_ms(150);
  }
  void type(const char* password) {
    for (const char* c = password; *c; ++c) squeeze(*c == 'R' ? sim::Hand::kRight : sim::Hand::kLeft);
  }
  void coag(bool down) {
    if (down) sim->scripted_operator().press(sim::Pedal::kCoag);
    else sim->scripted_operator().release(sim::Pedal::kCoag);
    run_ms(5);
  }

  Pose tip_world(int arm) { return assist.reading[arm].tip; }
};

StitchSelection marks_selection(const sim::World& world) {
  StitchSelection s;
  s.insertion_point = world.tissue().insertion_mark_world;
  s.extraction_point = world.tissue().extraction_mark_world;
  s.insertion_finger = s.extraction_finger = Vec3(0.0, 0.0, -1.0);
  return s;
}

// Puts PSM1 where its needle (the controller's belief of the default grasp) starts the path,
// on the IK branch that has the wrist mid-range at the middle of the path (solved there first),
// so the whole sweep stays inside the wrist's limits.
void place_psm1_at_path_start(Rig& rig, const StitchSelection& selection) {
  AssistController& c = rig.assist;
  StitchFrame frame;
  ASSERT_EQ(make_stitch_frame(selection, c.settings.stitch, &frame), StitchRejection::kNone);
  NeedlePath path;
  path.radius = frame.radius;
  path.base_angle = frame.base_angle;
  path.insertion_angle = c.settings.insertion_angle;
  path.extraction_angle = c.settings.extraction_angle;
  const Pose jaw_in_needle_tip = (c.needle_grasp[0].needle_in_tip * needle_tip_in_needle(c.needle_grasp[0].radius_m)).inverse();
  const int psm = static_cast<int>(ArmId::kPSM1);
  JointVector q = JointVector::Zero(rig.arms.model[psm].dof);
  q[2] = 0.12;
  IkSettings ik;
  ik.joints = 6;
  for (double sigma : {0.5, 0.0}) {
    const Pose jaw_world = frame.frame * path.tip_pose(sigma) * jaw_in_needle_tip;
    const Pose target = rig.arms.base_in_world[psm].inverse() * jaw_world;
    const IkResult r = solve_frame_pose(rig.arms.model[psm], rig.arms.workspace[psm], rig.arms.tip_frame[psm], target, ik, q);
    ASSERT_TRUE(r.converged) << "sigma " << sigma << ": " << r.position_error << " m, " << r.angle_error << " rad";
  }
  rig.sim->set_arm_state(psm, q, JointVector::Zero(q.size()));
}

}  // namespace

TEST(AssistOnSim, PasswordsArmModesAndCoagRunsThem) {
  Rig rig;
  rig.open(ParadigmKind::kSupervised);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kRight, 0.8);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kLeft, 0.8);
  rig.run_ms(300);
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kTeleopIdle);
  rig.type("RL");
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kSelectionArmed);
  rig.coag(true);
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kSelectionActive);
  rig.coag(false);
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kTeleopIdle);
  rig.type("RR");
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kInsertionArmed);
  rig.coag(true);  // no stitch yet: refused
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kInsertionArmed);
  EXPECT_EQ(rig.assist.fsm.last_action, FsmAction::kRefuseNoStitch);
  EXPECT_EQ(rig.loop.faults(), 0u);
}

TEST(AssistOnSim, TelemanipulationScalesTheMasterMotion) {
  Rig rig;
  rig.open(ParadigmKind::kSupervised);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kRight, 0.8);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kLeft, 0.8);
  rig.sim->scripted_operator().grab_handle(sim::Hand::kRight);
  rig.run_ms(300);
  rig.coag(true);
  ASSERT_EQ(rig.assist.fsm.state, FsmState::kTeleopActive);
  rig.run_ms(200);
  const Pose master0 = rig.tip_world(0), slave0 = rig.tip_world(2);
  Pose target = master0;
  target.p += Vec3(0.03, -0.02, 0.01);
  rig.sim->scripted_operator().move_hand_to(sim::Hand::kRight, target, 1.0, rig.now());
  rig.run_ms(2500);
  const Vec3 master_moved = rig.tip_world(0).p - master0.p;
  const Vec3 slave_moved = rig.tip_world(2).p - slave0.p;
  EXPECT_GT(master_moved.norm(), 0.025);
  EXPECT_NEAR((slave_moved - 0.2 * master_moved).norm(), 0.0, 0.1 * 0.2 * master_moved.norm())
      << "master " << master_moved.transpose() << " slave " << slave_moved.transpose();
  EXPECT_EQ(rig.loop.faults(), 0u);
}

TEST(AssistOnSim, SupervisedInsertionDrivesTheSimulatedNeedleAlongThePlannedCircle) {
  Rig rig;
  rig.open(ParadigmKind::kSupervised);
  sim::World& world = *rig.sim->world();
  const StitchSelection selection = marks_selection(world);
  place_psm1_at_path_start(rig, selection);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kRight, 0.8);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kLeft, 0.8);
  rig.run_ms(300);
  rig.type("RL");
  rig.coag(true);
  ASSERT_EQ(assist_select_stitch(rig.assist, selection), StitchRejection::kNone);
  rig.coag(false);
  rig.type("RR");
  rig.coag(true);
  ASSERT_EQ(rig.assist.fsm.state, FsmState::kInsertionActive);
  const StitchPlan plan = rig.assist.plan[0];
  double worst = 0.0;
  uint64_t allocations = 0;
  for (int k = 0; k < 7000 && !rig.assist.command[0].finished; ++k) {
    const test_support::AllocationScope scope;
    rig.run_ms(1);
    allocations += scope.allocations();
    const Vec3 tip_in_stitch = plan.frame.inverse() * world.needle_tip_world();
    worst = std::fmax(worst, distance_to_path(plan.path, tip_in_stitch));
  }
  EXPECT_TRUE(rig.assist.command[0].finished);
  EXPECT_LT(worst, 1.0e-3) << "the simulated needle tip left the planned circle by " << worst * 1e3 << " mm";
  const sim::NeedleState& needle = world.needle();
  EXPECT_TRUE(needle.entered);
  EXPECT_TRUE(needle.exited);
  EXPECT_LT((needle.entry_point_world - selection.insertion_point).norm(), 1.5e-3);
  EXPECT_LT((needle.exit_point_world - selection.extraction_point).norm(), 1.5e-3);
  EXPECT_GT(rig.assist.meter[0].samples, 1000u);
  EXPECT_EQ(rig.loop.faults(), 0u);
  if (test_support::allocation_counting_active()) {
    EXPECT_EQ(allocations, 0u);
  }
}

TEST(AssistOnSim, AnAxisFaultPutsEveryArmInTheSafeStateAndResetNeedsItCleared) {
  Rig rig;
  rig.open(ParadigmKind::kSupervised);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kRight, 0.8);
  rig.sim->scripted_operator().set_gripper(sim::Hand::kLeft, 0.8);
  rig.run_ms(200);
  rig.coag(true);
  ASSERT_EQ(rig.assist.fsm.state, FsmState::kTeleopActive);
  std::string error;
  ASSERT_GE(rig.sim->fault_injector().inject("amplifier_fault", static_cast<int>(ArmId::kPSM2), 1,
                                             rig.now() + 2 * kMs, 100 * kMs, &error), 0)
      << error;
  rig.run_ms(4);
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kFault);
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    EXPECT_EQ(rig.loop.last_output().arm[a].mode, HAL_MODE_DISABLED);
    EXPECT_EQ(rig.loop.last_output().arm[a].amplifier_enable, 0);
  }
  rig.sim->scripted_operator().press(sim::Pedal::kBicoag);  // fault still active: ignored
  rig.run_ms(5);
  rig.sim->scripted_operator().release(sim::Pedal::kBicoag);
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kFault);
  rig.run_ms(150);  // the injected fault ends
  rig.coag(false);
  rig.sim->scripted_operator().press(sim::Pedal::kBicoag);
  rig.run_ms(5);
  EXPECT_EQ(rig.assist.fsm.state, FsmState::kTeleopIdle);
}
