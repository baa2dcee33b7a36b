// A virtual surgeon's parameters: who sits at the console in the simulated user study.
//
// Each subject is drawn from stated distributions (docs/results.md, "The behaviour model") by a
// seeded generator, so a study is reproducible from its seed. The parameters describe the hand
// (impedance, tremor), the timing (reaction time, speed), the precision (where the fingers land
// when touching a mark, where the needle starts) and how often the failure modes the paper names
// happen to this subject.
#pragma once

#include <cstdint>

namespace suture::sim {

struct SubjectParams {
  int index = 0;
  uint64_t seed = 0;                     // this subject's own stream (trial noise is drawn from it)

  // Timing.
  double reaction_time_s = 0.25;         // from a cue on the display to the action
  double speed = 1.0;                    // movement speed factor: durations are divided by it
  double correction_period_s = 0.20;     // how often the hand's target is corrected while servoing

  // The hand on the handle.
  double hand_stiffness_n_per_m = 300.0;
  double hand_angular_stiffness = 0.30;  // N m/rad
  double tremor_force_N = 0.10;          // amplitude of the physiological tremor force
  double tremor_frequency_hz = 9.0;

  // Precision.
  double touch_error_m = 0.0006;         // sd of the fingertip's landing point around a mark
  double start_error_m = 0.0003;         // sd of the needle tip's start around the entry point
  double start_angle_error_rad = 0.03;   // sd of the needle's start orientation
  double push_direction_error_rad = 0.15;// sd of the push direction against the fixture (VF)
  double roll_overshoot = 0.06;          // the wrist rolls this fraction past the needed angle (mapping)

  // Telemanipulation habits (Sec. V of the paper).
  double linear_fraction = 0.35;         // insertion: share of the depth pushed straight before turning
  double linear_pull_probability = 0.6;  // extraction: a straight pull against the needle's curve
  double turn_coordination = 0.5;        // share of the translation a turn about the needle's centre needs

  // Failure modes, per stitch.
  double needle_displaced_probability = 0.15;  // the needle sits rotated in the jaw
  double needle_displacement_rad = 0.25;       // by this much along its arc (either sign)
  double bad_selection_probability = 0.10;     // one touch lands far from its mark
  double bad_selection_error_m = 0.0025;
};

// Subject `index` of a study seeded with `study_seed`: the same pair gives the same subject.
SubjectParams sample_subject(uint64_t study_seed, int index);

}  // namespace suture::sim
