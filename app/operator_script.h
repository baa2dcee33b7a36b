// A script for the simulated operator (sim_hal/operator.h) of `suture run` and `suture master`:
// what a person at the console does, one timed action a line, so a run on the simulated HAL can
// be driven from outside (the multi-process tests, a demonstration).
//
//   # seconds  action
//   0.0   gripper R 0.8            # pinch angle of the right (R, MTMR) or left (L, MTML) gripper, rad
//   0.2   grab R                   # the hand grips the handle where it is
//   1.0   press coag               # pedals: coag clutch camera camera- camera+ bicoag
//   1.5   move R 0.03 -0.02 0.01 1.0   # the hand takes the handle to its start pose + (dx dy dz) m,
//                                       # world axes, in 1.0 s (minimum jerk)
//   3.0   release coag
//   4.0   let-go R                 # the hand lets go of the handle
//   5.0   present 0                # head sensor: operator away (1: back)
//
// Times are seconds of the simulated clock from the start of the run. Every action is scheduled
// at start-up (the operator's queue holds 1024). Errors name the file and the line.
#pragma once

#include <string>

#include "core/model/model.h"
#include "sim_hal/operator.h"

namespace suture::app {

// handle_start[h]: where hand h's handle is at the start (world), for `move`.
bool load_operator_script(const char* path, sim::ScriptedOperator& op, const Pose handle_start[sim::kHandCount],
                          std::string* error);

}  // namespace suture::app
