// The assistive controller in the real loop on the simulated HAL with the tissue and the needle:
// passwords typed with the grippers, telemanipulation, a stitch, and a supervised insertion whose
// needle (the simulated one, not the controller's belief) follows the planned circle.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>

#include "core/assist/assist_controller.h"
#include "core/config/config.h"
#include "core/loop/control_loop.h"
#include "core/model/inverse_kinematics.h"
#include "core/model/kinematics.h"
#include "sim_hal/sim_backend.h"
#include "test/support/alloc_counter.h"
#include "test/support/assist_rig.h"

using namespace suture;

using test_support::AssistRig;
using test_support::kMs;
using test_support::marks_selection;

namespace {

void place_psm1_at_path_start(AssistRig& rig, const StitchSelection& selection) {
  std::string error;
  ASSERT_TRUE(test_support::place_psm1_at_path_start(rig, selection, &error)) << error;
}

void open(AssistRig& rig, ParadigmKind insertion) {
  std::string error;
  ASSERT_TRUE(rig.open(insertion, &error)) << error;
}

}  // namespace

TEST(AssistOnSim, PasswordsArmModesAndCoagRunsThem) {
  AssistRig rig;
  open(rig, ParadigmKind::kSupervised);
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
  AssistRig rig;
  open(rig, ParadigmKind::kSupervised);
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
  AssistRig rig;
  open(rig, ParadigmKind::kSupervised);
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
  // The phase's metrics close when the path is complete: its time is the trapezoid's duration.
  const PhaseMetrics& m = rig.assist.status.metrics[0];
  EXPECT_TRUE(m.success);
  EXPECT_NEAR(m.time_s, rig.assist.settings.paradigms.supervised.law.duration(), 2e-3);
  EXPECT_EQ(m.samples, static_cast<uint32_t>(std::lround(m.time_s * 1000.0)));
  EXPECT_LT(m.path_max_m, 1e-3);
  EXPECT_EQ(rig.loop.faults(), 0u);
  // The counted ticks ran the safety stage's plausibility check (issue 17) on both PSMs and MTMs.
  EXPECT_TRUE(rig.assist.plausibility.enabled);
  EXPECT_EQ(rig.assist.plausibility.reference_mode[HAL_ARM_PSM1], HAL_MODE_POSITION);
  EXPECT_EQ(rig.assist.plausibility.reference_mode[HAL_ARM_MTMR], HAL_MODE_EFFORT);
  EXPECT_EQ(rig.assist.status.plausibility_refusals, 0u);
  if (test_support::allocation_counting_active()) {
    EXPECT_EQ(allocations, 0u);
  }
}

TEST(AssistOnSim, AnAxisFaultPutsEveryArmInTheSafeStateAndResetNeedsItCleared) {
  AssistRig rig;
  open(rig, ParadigmKind::kSupervised);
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

// assist_init on a controller that has run starts over: the handles are aligned again from the
// next tick's poses (the new relation of MTMR to PSM1), nothing stays engaged.
TEST(AssistOnSim, InitialisingAgainStartsOverWithANewHandleAlignment) {
  AssistRig rig;
  open(rig, ParadigmKind::kSupervised);
  rig.run_ms(20);
  ASSERT_TRUE(rig.assist.aligned_at_start);
  rig.op().set_gripper(sim::Hand::kRight, 0.8);
  rig.op().grab_handle(sim::Hand::kRight);
  rig.run_ms(100);
  rig.coag(true);
  ASSERT_TRUE(rig.assist.engaged[0]);
  rig.coag(false);

  // PSM1 elsewhere, the controller initialised again with the same settings.
  JointVector q = rig.sim->arm(static_cast<int>(ArmId::kPSM1)).position();
  q[3] += 0.4;
  q[4] -= 0.3;
  rig.sim->set_arm_state(static_cast<int>(ArmId::kPSM1), q, JointVector::Zero(q.size()));
  std::string error;
  ASSERT_TRUE(assist_init(rig.assist, &rig.arms, rig.assist.settings, 1.0 / rig.config.loop.rate_hz, &error)) << error;
  EXPECT_FALSE(rig.assist.aligned_at_start);
  EXPECT_FALSE(rig.assist.engaged[0]);
  EXPECT_FALSE(rig.assist.engaged[1]);
  rig.run_ms(1);
  ASSERT_TRUE(rig.assist.aligned_at_start);
  const Mat3 expected = rig.assist.reading[static_cast<int>(ArmId::kMTMR)].tip.R.transpose() *
                        rig.assist.reading[static_cast<int>(ArmId::kPSM1)].tip.R;
  EXPECT_LT((rig.assist.pair_params[0].telemanipulation.handle_to_tip - expected).norm(), 1e-12);
}
