#include "core/assist/stiffness_filter.h"

#include <algorithm>
#include <cmath>

namespace suture {

double stiffness_for_phase(const StiffnessFilterParams& params, StitchPhase phase) {
  return phase == StitchPhase::kInsertion ? params.insertion_stiffness : params.extraction_stiffness;
}

void stiffness_filter_reset(StiffnessFilter& filter) {
  filter.k = 0.0;
  filter.k_dot = 0.0;
  filter.target = 0.0;
  filter.alpha = 0.0;
  filter.alpha_peak = 0.0;
  filter.engaged = false;
}

double stiffness_alpha(double gain, double target, double k) {
  if (!(k > 0.0)) return 0.0;
  return gain * (target - k) / (2.0 * k);
}

double stiffness_filter_step(StiffnessFilter& filter, double target, double dt) {
  const StiffnessFilterParams& p = filter.params;
  if (!(target > 0.0) || !std::isfinite(target)) {
    stiffness_filter_reset(filter);
    return 0.0;
  }
  const double k_min = std::max(p.k_min, 1e-6);
  const double kd = std::min(std::max(target, k_min), std::max(p.k_max, k_min));
  const double gain = std::max(p.gain, 0.0);
  if (!filter.engaged) {
    filter.engaged = true;
    filter.k = k_min;
    filter.alpha_peak = 0.0;
  }
  filter.target = kd;
  // alpha at the start of the step (k can be the smallest of the step here).
  const double alpha_start = stiffness_alpha(gain, kd, filter.k);
  if (dt > 0.0 && std::isfinite(dt)) {
    if (dt != filter.cached_dt) {
      filter.cached_dt = dt;
      filter.cached_decay = std::exp(-gain * dt);
    }
    filter.k = kd + (filter.k - kd) * filter.cached_decay;
  }
  filter.k_dot = gain * (kd - filter.k);
  filter.alpha = stiffness_alpha(gain, kd, filter.k);
  filter.alpha_peak = std::max({filter.alpha_peak, alpha_start, filter.alpha});
  return filter.k;
}

}  // namespace suture
