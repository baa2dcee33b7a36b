// The controller the loop runs until an assistive mode is engaged: masters float under gravity
// compensation (effort = g(q), gripper undriven), slaves hold their position.
#pragma once

#include "core/robot/arm_set.h"
#include "hal/hal.h"

namespace suture {

struct GravityHoldController {
  ArmSet* arms = nullptr;
};

// LoopCallbacks-compatible: returns false (fault) on a non-finite reading of a present arm.
bool gravity_hold_tick(void* controller, const hal_input_frame& in, hal_output_frame& out);

}  // namespace suture
