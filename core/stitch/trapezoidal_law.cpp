#include "core/stitch/trapezoidal_law.h"

#include <cmath>

namespace suture {

double TrapezoidalLaw::peak_velocity() const {
  // Triangle when v^2 / a > 1 (the ramps alone would overshoot the unit distance).
  return std::fmin(velocity_max, std::sqrt(acceleration_max));
}

double TrapezoidalLaw::accelerating_time() const { return peak_velocity() / acceleration_max; }

double TrapezoidalLaw::duration() const { return accelerating_time() + 1.0 / peak_velocity(); }

void TrapezoidalLaw::evaluate(double t, double* sigma, double* rate, double* acceleration) const {
  const double v = peak_velocity(), a = acceleration_max, tc = accelerating_time(), tf = duration();
  if (t <= 0.0) {
    *sigma = 0.0, *rate = 0.0, *acceleration = 0.0;
  } else if (t < tc) {
    *sigma = 0.5 * a * t * t, *rate = a * t, *acceleration = a;
  } else if (t <= tf - tc) {
    *sigma = v * (t - 0.5 * tc), *rate = v, *acceleration = 0.0;
  } else if (t < tf) {
    const double left = tf - t;
    *sigma = 1.0 - 0.5 * a * left * left, *rate = a * left, *acceleration = -a;
  } else {
    *sigma = 1.0, *rate = 0.0, *acceleration = 0.0;
  }
}

}  // namespace suture
