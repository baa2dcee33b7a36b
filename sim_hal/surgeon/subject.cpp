#include "sim_hal/surgeon/subject.h"

#include "sim_hal/random.h"

#include <algorithm>
#include <cmath>

namespace suture::sim {

namespace {

double clamped_normal(Random& r, double mean, double sd, double lo, double hi) {
  return std::clamp(r.normal(mean, sd), lo, hi);
}

}  // namespace

SubjectParams sample_subject(uint64_t study_seed, int index) {
  // One stream per subject, independent of how many subjects the study has.
  uint64_t mix = study_seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(index) + 1;
  Random r(splitmix64(&mix));
  SubjectParams p;
  p.index = index;
  p.seed = r.next();
  p.reaction_time_s = clamped_normal(r, 0.25, 0.05, 0.15, 0.40);
  p.speed = clamped_normal(r, 1.0, 0.2, 0.6, 1.5);
  p.correction_period_s = clamped_normal(r, 0.20, 0.04, 0.12, 0.30);
  p.hand_stiffness_n_per_m = clamped_normal(r, 300.0, 60.0, 150.0, 450.0);
  p.hand_angular_stiffness = clamped_normal(r, 0.30, 0.05, 0.18, 0.45);
  p.tremor_force_N = r.uniform(0.04, 0.15);
  p.tremor_frequency_hz = r.uniform(8.0, 12.0);
  p.touch_error_m = r.uniform(0.0003, 0.0008);
  p.start_error_m = r.uniform(0.0001, 0.0004);
  p.start_angle_error_rad = r.uniform(0.01, 0.04);
  p.push_direction_error_rad = r.uniform(0.05, 0.25);
  p.roll_overshoot = r.uniform(0.03, 0.10);
  p.linear_fraction = r.uniform(0.2, 0.5);
  p.turn_coordination = r.uniform(0.3, 0.8);
  return p;
}

}  // namespace suture::sim
