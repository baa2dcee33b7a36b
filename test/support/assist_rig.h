// The assistive controller in the real control loop on the simulated HAL with its world (tissue,
// needle, trocar sensors): shared by the integration tests (test/unit/test_assist_*_on_sim.cpp)
// and the tick benchmark (test/bench/bench_tick.cpp). No gtest here: failures are returned as
// false with a reason, so the benchmark can use it too.
//
// Everything is allocated by open(); running the loop allocates nothing (the optional input
// recorder writes into a buffer the caller allocated before).
#pragma once

#include <cstddef>
#include <string>

#include "core/assist/assist_controller.h"
#include "app/run_config.h"
#include "core/loop/control_loop.h"
#include "core/robot/arm_set.h"
#include "sim_hal/sim_backend.h"

namespace suture::test_support {

constexpr int64_t kMs = 1000000;

struct AssistRig {
  RunConfig config;
  ArmSet arms;
  AssistController assist;
  ControlLoop loop;
  sim::SimBackend* sim = nullptr;
  hal_backend* handle = nullptr;

  // Input recorder: while `record` is set, every tick's input frame is copied to
  // record[recorded++] until `record_capacity` frames are held.
  hal_input_frame* record = nullptr;
  size_t record_capacity = 0;
  size_t recorded = 0;

  AssistRig() = default;
  AssistRig(const AssistRig&) = delete;
  AssistRig& operator=(const AssistRig&) = delete;
  ~AssistRig();

  // config/default.json, the simulated backend with its world (the defaults, or `world`), the
  // controller with `settings`, and the loop (not yet stepped). false with *error on any failure.
  bool open(const AssistSettings& settings, std::string* error, const sim::WorldParams* world = nullptr);
  bool open(ParadigmKind insertion, std::string* error);

  int64_t now() const { return sim->now_ns(); }
  void run_ms(int ms) { loop.run(static_cast<uint64_t>(ms)); }
  sim::ScriptedOperator& op() { return sim->scripted_operator(); }
  sim::World& world() { return *sim->world(); }

  // One gripper squeeze (closed 150 ms, open 150 ms), as a person types a password character.
  void squeeze(sim::Hand hand, double open_angle = 0.8);
  void type(const char* password);
  // Coag down or up, then 5 ms.
  void coag(bool down);

  // The controller's reading of an arm's tip (world).
  const Pose& tip_world(int arm) const { return assist.reading[arm].tip; }
};

// The stitch the tissue's two marks define, touched with the finger straight down.
StitchSelection marks_selection(const sim::World& world);

// The planned insertion path of `selection` with the controller's angles (what the controller
// builds when it stores the stitch, before any adaptation). false if the stitch is refused.
bool planned_insertion(const AssistController& c, const StitchSelection& selection, StitchPlan* plan);

// Solves a PSM's joints 0-5 so its tool tip reaches each of `count` world poses in turn, each
// solve starting from the previous solution (`q` is the first guess in, the last solution out):
// solving at the middle of a path first keeps that IK branch (wrist mid-range) for the rest.
// The jaw joint of `q` is left as given. false with *error if one does not converge.
bool solve_psm_poses(AssistRig& rig, int psm, const Pose* tip_in_world, int count, JointVector* q,
                     std::string* error);

// PSM1 where its needle (the controller's belief of the default grasp) starts the insertion
// path, on the IK branch with the wrist mid-range at the middle of the path.
bool place_psm1_at_path_start(AssistRig& rig, const StitchSelection& selection, std::string* error);

// Runs the set-up common to every insertion: both grippers open, both hands holding their
// handles where they are, 300 ms of settling, "RL", coag, the marks' stitch selected, coag up.
// Leaves the FSM in telemanipulation idle with the stitch stored. false with *error if refused.
bool select_marks_stitch(AssistRig& rig, std::string* error);

}  // namespace suture::test_support
