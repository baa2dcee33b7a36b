#include "sim_hal/surgeon/phase_behaviours.h"

#include <algorithm>

#include "sim_hal/random.h"
#include "sim_hal/surgeon/aim.h"

namespace suture::sim {

BehaviourOutcome orientation_roll(const SurgeonContext& ctx) {
  VirtualSurgeon& surgeon = *ctx.surgeon;
  const SubjectParams& subject = surgeon.subject();
  const World& world = *ctx.world;
  // The eye's judgement of the angle left, off by a factor drawn once per phase from the
  // subject's own stream (the same in every paradigm that judges it).
  Random judgement(subject_stream_seed(subject, DrawStream::kJudgement) + static_cast<uint64_t>(ctx.pair));
  const double judged = std::max(0.1, 1.0 + judgement.normal(0.0, subject.judgement_error));
  surgeon.relax(ctx.hand, 2.0);
  const double radius = world.params().needle.radius_m;
  const double budget = 1.5 * std::max(ctx.sweep_rad, remaining_turn(world, ctx.pair, ctx.emerge_angle_rad));
  double rolled = 0.0;
  PhaseWatch watch(ctx);
  while (!watch.over(rolled >= budget)) {
    double left = judged * remaining_turn(world, ctx.pair, ctx.emerge_angle_rad);
    // The needle looks far enough out but the display does not show the path done: in the
    // insertion the surgeon keeps rolling, as if one tolerance of the mark were left. In the
    // extraction the tail is out (its end event): the camera shows the needle free of the tissue and
    // the surgeon stops rolling, as the VF's stops pulling (guidance_push.cpp). Rolling on to the
    // display's end carried the needle, pivoted in PSM2's plain jaw, back onto the surface, where
    // it started a new bite, and the stitch was judged not pulled through (seed 1, subjects 11, 16).
    const bool tail_out = ctx.pair == 1 && watch.ended();
    if (tail_out) {
      left = 0.0;
    } else if (ctx.hold_until_path_done && watch.ended() && !ctx.shows_path_done()) {
      left = std::max(left, ctx.aim_tolerance_m / radius);
    }
    const double period = subject.correction_period_s;
    const double step = std::min(budget - rolled, wanted_turn_rate(subject, left, radius, ctx.aim_tolerance_m) * period);
    int64_t until = surgeon.now() + static_cast<int64_t>(period * 1e9);
    if (step > 0.0) {
      const Vec3 axis = surgeon.handle(ctx.hand).R * ctx.roll_axis_in_handle.normalized();
      until = std::max(until, surgeon.move_hand(ctx.hand, Vec3::Zero(), Eigen::AngleAxisd(step, axis).toRotationMatrix(), period));
      rolled += step;
    }
    while (surgeon.now() < until && !watch.over(rolled >= budget)) {
      ctx.tick();
      watch.update();
    }
  }
  return BehaviourOutcome{watch.ended(), watch.end_s(), 0.0};
}

}  // namespace suture::sim
