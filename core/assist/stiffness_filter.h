// First-order filter of the virtual-fixture stiffness k of eq. (9) (Sec. IV-A):
//
//   k-dot = K_p (k_d - k),   K_p > 0,   k_d = 300 N/m (insertion) or 150 N/m (extraction)
//
// updated with its exact discretisation  k(t + dt) = k_d + (k(t) - k_d) e^{-K_p dt},  so a
// sequence of steps of any length reproduces k(t) = k_d + (k0 - k_d) e^{-K_p t} to rounding.
//
// Passivity (footnote 3, Kronander & Billard): the time-varying stiffness is passive with an
// injected damping D_vf > alpha M, where alpha makes K-dot_vf - 2 alpha K_vf negative
// semi-definite, i.e. alpha >= k-dot / (2 k) at every instant. For this filter
//   alpha(k) = K_p (k_d - k) / (2 k) = (K_p / 2) (k_d / k - 1),
// which is finite only for k > 0 and largest where k is smallest. The filter therefore never
// starts from zero: on engagement (the first step with a positive target) k jumps to k_min.
// alpha_peak is the largest alpha over the continuous trajectory since that engagement (alpha
// is monotone in k and k is monotone within a step, so the maximum over a step is at one of
// its ends): the constant alpha of Kronander and Billard's storage function.
//
// A target <= 0 disengages the fixture at once (k = 0). Decreasing the stiffness releases
// energy, so it needs no damping (alpha < 0). No allocation, no throw, no system call.
#pragma once

#include <cstdint>

#include "core/assist/paradigm.h"

namespace suture {

struct StiffnessFilterParams {
  double gain = 2.0;                   // K_p, 1/s (time constant 0.5 s)
  double k_min = 75.0;                 // N/m: engagement value, and the floor of a positive target
  double k_max = 1000.0;               // N/m: ceiling of the target
  double insertion_stiffness = 300.0;  // k_d for needle insertion, N/m (Sec. IV-A)
  double extraction_stiffness = 150.0; // k_d for needle extraction, N/m
};

struct StiffnessFilter {
  StiffnessFilterParams params;
  double k = 0.0;           // N/m, after the last step (0: disengaged)
  double k_dot = 0.0;       // N/(m s), K_p (k_d - k) after the last step
  double target = 0.0;      // k_d of the last step, after clamping to [k_min, k_max]
  double alpha = 0.0;       // k_dot / (2 k) after the last step, 1/s (0 when disengaged)
  double alpha_peak = 0.0;  // max of alpha since engagement, 1/s (>= 0)
  bool engaged = false;
  // Cached e^{-K_p dt} for the last dt (the loop period is constant).
  double cached_dt = -1.0;
  double cached_decay = 1.0;
};

// k_d for a stitch phase.
double stiffness_for_phase(const StiffnessFilterParams& params, StitchPhase phase);

// Disengages: k = 0, alpha = alpha_peak = 0.
void stiffness_filter_reset(StiffnessFilter& filter);

// alpha(k) = K_p (k_d - k) / (2 k) for k > 0 (0 for k <= 0).
double stiffness_alpha(double gain, double target, double k);

// One period dt towards target (N/m). target <= 0 disengages. Returns k.
double stiffness_filter_step(StiffnessFilter& filter, double target, double dt);

}  // namespace suture
