// The scenarios of the hardware-in-the-loop runs, as what happens on the robot's side: the
// set-up of the simulated arms and the scripted operator's actions, at absolute simulated times.
// The drive emulator runs them behind the bus; the reference run applies the same calls to the
// "sim" backend in-process; the two must then give the same trajectories.
//
//   telemanipulation  both grippers open, the right hand grips MTMR, coag at 0.3 s (teleop),
//                     the hand moves the handle 3 cm, -2 cm, 1 cm in 1 s from 0.5 s; 3 s.
//   stitch            PSM1 placed at the insertion start of the phantom's marks; "RL", coag
//                     (the controller takes the stitch at the marks), "RR", coag: the supervised
//                     paradigm drives the needle; coag up at 7.5 s; 7.6 s.
#pragma once

#include <cstdint>
#include <string>

#include "core/config/config.h"
#include "sim_hal/sim_backend.h"

namespace suture::sim {

enum class HilScenario : uint8_t { kTelemanipulation, kStitch, kCount };

const char* hil_scenario_name(HilScenario scenario);
bool hil_scenario_from_name(const char* name, HilScenario* out);
int64_t hil_scenario_duration_ns(HilScenario scenario);

// Places the arms and schedules the operator on `sim` (opened from `config`, clock at 0).
bool hil_scenario_prepare(HilScenario scenario, const Config& config, SimBackend& sim, std::string* error);

}  // namespace suture::sim
