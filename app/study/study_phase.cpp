#include "app/study/study_phase.h"

#include <algorithm>

namespace suture::app {

Vec3 needle_travel(const sim::World& world) { return world.needle().tip_frame_world.col(0); }

namespace {

// What the surgeon is given for a phase of pair `phase.pair`: the console, the world it sees, the
// display's cues, and what it knows of the task.
sim::SurgeonContext phase_context(Session& s, const StudySetup& setup, ParadigmKind paradigm, const PhaseRun& phase,
                                  double sweep) {
  const PairCommand& cmd = s.assist.command[phase.pair];
  const int pair = phase.pair;
  sim::SurgeonContext ctx;
  ctx.surgeon = s.surgeon.get();
  ctx.world = s.sim->world();
  ctx.tick = [&s] { s.tick(); };
  if (setup.observe_phase) {
    auto observation = [&s, pair] {
      PhaseObservation o;
      o.time_s = s.now_s();
      o.pair = pair;
      o.world = s.sim->world();
      o.surgeon = s.surgeon.get();
      o.monitor_scaling = (s.assist.tick.safety.findings & kSafetyScaledCollision) != 0;
      o.monitor_refused = (s.assist.tick.safety.findings & kSafetyRefusedCollision) != 0;
      o.tracking_error_m = s.assist.command[pair].tracking_error;
      return o;
    };
    ctx.tick = [&s, &setup, observation] {
      s.tick();
      setup.observe_phase(observation());
    };
    ctx.noted = [&setup, observation](sim::SurgeonNote what, double value) {
      PhaseObservation o = observation();
      o.is_note = true;
      o.note = what;
      o.value = value;
      setup.observe_phase(o);
    };
  }

  ctx.phase_ended = [&s, pair] { return s.phase_end_event(pair); };
  ctx.faulted = [&s] { return s.faulted(); };
  ctx.shows_path_done = [&cmd] { return cmd.finished; };
  ctx.path_left_rad = [&cmd, sweep] { return std::max(0.0, 1.0 - cmd.sigma) * sweep; };
  const FsmState regrasp_state = pair == 0 ? FsmState::kInsertionRegrasp : FsmState::kExtractionRegrasp;
  ctx.shows_regrasp = [&s, regrasp_state] { return s.assist.fsm.state == regrasp_state; };
  ctx.pair = phase.pair;
  ctx.hand = phase.hand;
  ctx.psm = phase.psm;
  ctx.timeout_s = setup.phase_timeout_s;
  ctx.phase_start_s = s.meter.running() && s.meter.pair() == pair ? s.meter.start_s() : -1.0;
  ctx.emerge_angle_rad = s.assist.settings.extraction_angle;
  ctx.aim_tolerance_m = setup.success_tolerance_m;
  ctx.telemanipulation_scale = setup.settings.paradigms.telemanipulation.scale;
  ctx.sweep_rad = sweep;
  ctx.grasp_sweep_rad = pair == 0 ? s.assist.settings.insertion_grasp_sweep : s.assist.settings.extraction_grasp_sweep;
  ctx.straight_tail_m = setup.config.assist.extraction_straight_tail_m;
  ctx.straight_path_direction = [&s, pair](Vec3* direction) {
    const StitchPlan& plan = s.assist.plan[1];
    if (pair != 1 || !(plan.path.straight_length > 0.0) || plan.path.arc_sweep() > 1e-9) return false;
    *direction = plan.frame.R * plan.path.straight_direction();
    return true;
  };
  // The extraction's grasps all come through the same caller: its first is the one before any
  // regrasp of the phase (the display counts them).
  ctx.first_grasp = pair == 0 ? phase.first_grasp : s.assist.regrasps == 0;
  ctx.roll_axis_in_handle = setup.settings.paradigms.shared_mapping.roll_axis;
  ctx.adaptation_force_threshold_N = setup.settings.adaptation.force_threshold;
  ctx.hold_until_path_done = paradigm != ParadigmKind::kTelemanipulation;
  return ctx;
}

}  // namespace

std::string regrasp_in_phase(Session& s, const StudySetup& setup, const PhaseRun& phase, const sim::GraspStart& start) {
  const sim::SurgeonContext ctx = phase_context(s, setup, s.assist.settings.insertion_paradigm, phase, 0.0);
  return sim::insertion_regrasp(ctx, start);
}

bool run_phase(Session& s, const StudySetup& setup, ParadigmKind paradigm, const PhaseRun& phase, double sweep,
               PhaseOutcome* out, sim::BehaviourOutcome* behaviour) {
  sim::VirtualSurgeon& surgeon = *s.surgeon;
  const sim::SurgeonContext ctx = phase_context(s, setup, paradigm, phase, sweep);

  const int clutches = surgeon.clutches();
  const double clutch_time = surgeon.clutch_time_s();
  sim::BehaviourOutcome outcome;
  switch (paradigm) {
    case ParadigmKind::kSupervised:
      outcome = sim::supervised_watch(ctx);
      break;
    case ParadigmKind::kSharedVirtualFixture:
      outcome = sim::guidance_push(ctx);
      break;
    case ParadigmKind::kSharedMapping: {
      // The mapping holds the needle on its path whatever the master does: a miss seen before
      // the entry is corrected by moving the stitch (adaptation). The VF lets the push steer the
      // needle itself (guidance_push).
      const double corrected = phase.pair == 0 && phase.first_grasp ? sim::entry_correction(ctx) : 0.0;
      outcome = sim::orientation_roll(ctx);
      outcome.corrected_m = corrected;
      break;
    }
    case ParadigmKind::kTelemanipulation:
      outcome = sim::telemanipulated_stitch(ctx);
      break;
    default:
      break;
  }
  // time_s and completed are the phase meter's (Session::stop_sampling), by the same end event.
  out->run = true;
  out->corrected_m = outcome.corrected_m;
  out->clutches += surgeon.clutches() - clutches;
  out->clutch_time_s += surgeon.clutch_time_s() - clutch_time;
  if (behaviour) *behaviour = outcome;
  return outcome.ended;
}

}  // namespace suture::app
