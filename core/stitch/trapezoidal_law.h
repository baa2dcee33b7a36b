// The trapezoidal velocity profile for sigma(t) from 0 to 1 (Siciliano et al., Robotics,
// Sec. 4.2.1): accelerate at a_max, cruise at v_max, decelerate; a triangle when 1 is too
// short to reach v_max.
#pragma once

namespace suture {

struct TrapezoidalLaw {
  double velocity_max = 0.2;      // 1/s
  double acceleration_max = 0.4;  // 1/s^2

  double accelerating_time() const;  // t_c
  double duration() const;           // t_f
  double peak_velocity() const;
  // sigma, its rate and acceleration at time t (clamped to [0, duration]).
  void evaluate(double t, double* sigma, double* rate, double* acceleration) const;
};

}  // namespace suture
