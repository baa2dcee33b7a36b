// The controller side of a hardware-in-the-loop scenario: the configuration's backend opened
// through the program's backend table (app/backends.h, as `suture` opens it), the assist
// controller and the control loop, for the scenario's duration. Nothing here knows the bus:
// with /hal/backend "socketcan" the robot (and the scripted operator) is the drive emulator
// behind vcan; with "sim" this program applies the same scenario to the simulated HAL
// in-process, which is the reference run the HIL check compares with.
//
//   hil_controller --config FILE --scenario NAME --log FILE [--ticks N] [--expect-fault] [--backend sim]
//
// The log has one CSV row per tick: the input it read (PSM1, PSM2, MTMR joints), what it
// commanded (MTMR efforts, PSM1 positions), the FSM state, and the backend's latched faults.
// Exit 0: the scenario ran without a fault (stitch: the needle came through); with
// --expect-fault, a fault was reported (the run goes on past --ticks, up to 10 s of wall time,
// until one is) and every arm was commanded safe from that tick on.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "app/config_file.h"
#include "app/realtime.h"
#include "app/backends.h"
#include "core/assist/assist_config.h"
#include "core/assist/assist_controller.h"
#include "app/run_config.h"
#include "core/loop/control_loop.h"
#include "core/robot/arm_set.h"
#include "hal/monotonic_clock.h"
#include "sim_hal/can_emulator/hil_scenarios.h"
#include "sim_hal/sim_backend.h"
#include "sim_hal/world.h"

using namespace suture;

namespace {

struct Run {
  AssistController* assist = nullptr;
  hal_handle hal{};
  FILE* log = nullptr;
  StitchSelection marks;
  bool stitch = false;
  bool selected = false;
  bool finished = false;   // the insertion path completed at some tick
  uint64_t tick = 0;
  int64_t first_fault_tick = -1;
  bool safe_after_fault = true;
  char fault_message[160] = {};
};

bool all_safe(const hal_output_frame& out) {
  for (int a = 0; a < HAL_ARM_COUNT; ++a) {
    if (out.arm[a].mode != HAL_MODE_DISABLED || out.arm[a].amplifier_enable) return false;
  }
  return true;
}

bool controller(void* context, const hal_input_frame& in, hal_output_frame& out) {
  Run& r = *static_cast<Run*>(context);
  const bool ok = assist_tick(r.assist, in, out);
  // The surgeon's selection at the phantom's marks, when the selection phase is active.
  if (r.stitch && !r.selected && r.assist->fsm.state == FsmState::kSelectionActive) {
    r.selected = assist_select_stitch(*r.assist, r.marks) == StitchRejection::kNone;
  }
  if (r.assist->fsm.state == FsmState::kInsertionActive && r.assist->command[0].finished) r.finished = true;
  return ok;
}

void telemetry(void* context, const hal_input_frame& in, const hal_output_frame& out, const LoopStatistics&,
               uint32_t loop_faults) {
  Run& r = *static_cast<Run*>(context);
  hal_fault_report report{};
  r.hal.methods->faults(r.hal.backend, &report);
  if (report.latched && r.first_fault_tick < 0) {
    r.first_fault_tick = static_cast<int64_t>(r.tick);
    std::snprintf(r.fault_message, sizeof r.fault_message, "%s", report.last_message);
  }
  if (r.first_fault_tick >= 0 && !all_safe(out)) r.safe_after_fault = false;
  if (r.log) {
    std::fprintf(r.log, "%llu,%lld,%d,%u,%u", static_cast<unsigned long long>(r.tick),
                 static_cast<long long>(in.timestamp_ns), static_cast<int>(r.assist->fsm.state), loop_faults,
                 report.latched);
    for (int a : {HAL_ARM_PSM1, HAL_ARM_PSM2}) {
      for (int i = 0; i < 7; ++i) std::fprintf(r.log, ",%.9g", in.arm[a].position[i]);
    }
    for (int i = 0; i < 8; ++i) std::fprintf(r.log, ",%.9g", in.arm[HAL_ARM_MTMR].position[i]);
    for (int i = 0; i < 7; ++i) std::fprintf(r.log, ",%.9g", out.arm[HAL_ARM_MTMR].effort[i]);
    for (int i = 0; i < 7; ++i) std::fprintf(r.log, ",%.9g", out.arm[HAL_ARM_PSM1].position[i]);
    std::fprintf(r.log, ",%d,%.6f\n", all_safe(out) ? 1 : 0, r.assist->status.sigma);
  }
  ++r.tick;
}

}  // namespace

int main(int argc, char** argv) {
  const char* config_path = nullptr;
  const char* scenario_name = "telemanipulation";
  const char* log_path = nullptr;
  long ticks = -1;
  bool expect_fault = false;
  const char* backend_name = nullptr;  // overrides /hal/backend: the reference run on "sim"
  for (int i = 1; i < argc; ++i) {
    const bool v = i + 1 < argc;
    if (!std::strcmp(argv[i], "--config") && v) config_path = argv[++i];
    else if (!std::strcmp(argv[i], "--scenario") && v) scenario_name = argv[++i];
    else if (!std::strcmp(argv[i], "--log") && v) log_path = argv[++i];
    else if (!std::strcmp(argv[i], "--ticks") && v) ticks = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--expect-fault")) expect_fault = true;
    else if (!std::strcmp(argv[i], "--backend") && v) backend_name = argv[++i];
    else {
      std::fprintf(stderr, "hil_controller: unknown argument '%s'\n", argv[i]);
      return 2;
    }
  }
  static RunConfig config;
  ConfigErrors errors;
  if (!config_path || !load_config(config_path, &config, &errors)) {
    if (!config_path) std::fprintf(stderr, "hil_controller: --config is required\n");
    errors.print(stderr);
    return 2;
  }
  if (backend_name) {
    if (!std::strcmp(backend_name, "sim")) config.hal.backend = HalBackend::kSim;
    else if (!std::strcmp(backend_name, "socketcan")) config.hal.backend = HalBackend::kSocketCan;
    else {
      std::fprintf(stderr, "hil_controller: --backend sim or socketcan\n");
      return 2;
    }
  }
  sim::HilScenario scenario;
  if (!sim::hil_scenario_from_name(scenario_name, &scenario)) {
    std::fprintf(stderr, "hil_controller: unknown scenario '%s'\n", scenario_name);
    return 2;
  }
  static ArmSet arms;
  static AssistController assist;
  AssistSettings settings;
  std::string error;
  if (!load_arm_set(config, &arms, &error) || !assist_settings_from(config, &settings, &error)) {
    std::fprintf(stderr, "hil_controller: %s\n", error.c_str());
    return 1;
  }
  if (scenario == sim::HilScenario::kStitch) settings.insertion_paradigm = ParadigmKind::kSupervised;
  if (!assist_init(assist, &arms, settings, 1.0 / config.loop.rate_hz, &error)) {
    std::fprintf(stderr, "hil_controller: %s\n", error.c_str());
    return 1;
  }
  app::OpenedBackend backend;
  if (!app::open_backend(config, &backend, &error)) {
    std::fprintf(stderr, "hil_controller: %s\n", error.c_str());
    return 1;
  }
  if (config.hal.backend == HalBackend::kSim) {
    auto* sim = static_cast<sim::SimBackend*>(backend.typed);
    if (!sim::hil_scenario_prepare(scenario, config, *sim, &error)) {
      std::fprintf(stderr, "hil_controller: %s\n", error.c_str());
      app::close_backend(backend);
      return 1;
    }
  }
  static Run run;
  run.assist = &assist;
  run.hal = backend.handle;
  run.stitch = scenario == sim::HilScenario::kStitch;
  {
    static sim::World world;  // the controller's knowledge of where the phantom's marks are
    if (!world.init(sim::WorldParams(), static_cast<unsigned>(config.sim.seed), &error)) {
      std::fprintf(stderr, "hil_controller: %s\n", error.c_str());
      return 1;
    }
    run.marks.insertion_point = world.tissue().insertion_mark_world;
    run.marks.extraction_point = world.tissue().extraction_mark_world;
    run.marks.insertion_finger = run.marks.extraction_finger = Vec3(0.0, 0.0, -1.0);
  }
  if (log_path) {
    run.log = std::fopen(log_path, "w");
    if (!run.log) {
      std::fprintf(stderr, "hil_controller: cannot write %s\n", log_path);
      return 1;
    }
    std::fprintf(run.log, "tick,t_ns,fsm,loop_faults,hal_faults");
    for (const char* arm : {"PSM1", "PSM2"}) {
      for (int i = 0; i < 7; ++i) std::fprintf(run.log, ",%s_q%d", arm, i);
    }
    for (int i = 0; i < 8; ++i) std::fprintf(run.log, ",MTMR_q%d", i);
    for (int i = 0; i < 7; ++i) std::fprintf(run.log, ",MTMR_effort%d", i);
    for (int i = 0; i < 7; ++i) std::fprintf(run.log, ",PSM1_cmd%d", i);
    std::fprintf(run.log, ",safe,sigma\n");
  }
  static ControlLoop loop;
  const LoopSettings loop_settings = app::loop_settings_from(config);
  LoopCallbacks callbacks;
  callbacks.context = &run;
  callbacks.controller = controller;
  callbacks.telemetry = telemetry;
  if (!loop.start(backend.handle, loop_settings, callbacks)) {
    std::fprintf(stderr, "hil_controller: the loop refused its settings\n");
    return 1;
  }
  const uint64_t n = ticks > 0 ? static_cast<uint64_t>(ticks)
                               : static_cast<uint64_t>(sim::hil_scenario_duration_ns(scenario) * config.loop.rate_hz / 1e9);
  loop.run(n);
  // A fault that takes wall time to show (a heartbeat timeout) while the sync clock races ahead:
  // keep going, up to 10 s, until it does.
  if (expect_fault) {
    const double t0_s = monotonic_now_s();
    for (;;) {
      if (run.first_fault_tick >= 0 || monotonic_now_s() - t0_s > 10.0) break;
      loop.step();
    }
    loop.run(5);  // and a few periods in the safe state
  }
  const LoopStatistics& s = loop.statistics();
  std::printf("hil_controller: %s on %s, %llu ticks at %.0f Hz, %llu overruns, worst tick %.0f us, fsm %s\n",
              scenario_name, hal_backend_name(config.hal.backend), static_cast<unsigned long long>(s.ticks),
              config.loop.rate_hz, static_cast<unsigned long long>(s.overruns), s.worst_tick_ns * 1e-3,
              fsm_state_name(assist.fsm.state));
  int status = 0;
  if (expect_fault) {
    if (run.first_fault_tick < 0) {
      std::printf("hil_controller: FAIL: no fault was reported\n");
      status = 1;
    } else {
      std::printf("hil_controller: fault at tick %lld: %s; every arm commanded safe from then: %s\n",
                  static_cast<long long>(run.first_fault_tick), run.fault_message, run.safe_after_fault ? "yes" : "NO");
      status = run.safe_after_fault ? 0 : 1;
    }
  } else {
    if (loop.faults() != 0 || run.first_fault_tick >= 0) {
      std::printf("hil_controller: FAIL: fault %s (loop faults 0x%x)\n", run.fault_message, loop.faults());
      status = 1;
    }
    if (run.stitch) {
      const bool finished = run.finished;
      std::printf("hil_controller: stitch selected %s, insertion finished %s\n", run.selected ? "yes" : "no",
                  finished ? "yes" : "no");
      if (!finished) status = 1;
    }
  }
  if (run.log) std::fclose(run.log);
  app::close_backend(backend);
  return status;
}
