// The metrics of Sec. V per stitch phase (insertion or extraction): execution time, mean and max
// out-of-tangent force, RMS and max distance of the needle tip from the planned circle, and
// success. Accumulated tick by tick with no allocation.
#pragma once

#include <cstdint>

#include "core/stitch/needle_path.h"

namespace suture {

struct PhaseMetrics {
  double time_s = 0.0;
  double fnt_mean_N = 0.0;
  double fnt_max_N = 0.0;
  double path_rms_m = 0.0;
  double path_max_m = 0.0;
  uint32_t samples = 0;
  bool success = false;
};

// Distance from a point (stitch frame) to the planned arc: to the circle where the point's angle
// falls on the arc, else to the nearer end of the arc.
double distance_to_path(const NeedlePath& path, const Vec3& point_in_stitch);

struct PhaseMeter {
  double elapsed_s = 0.0;
  double fnt_sum = 0.0;
  double fnt_max = 0.0;
  double error_squared_sum = 0.0;
  double error_max = 0.0;
  uint32_t samples = 0;
};

void meter_reset(PhaseMeter& m);
void meter_sample(PhaseMeter& m, double dt, double fnt_N, double path_error_m);
PhaseMetrics meter_result(const PhaseMeter& m, bool success);

// Success of a stitch: the tip left the tissue within `tolerance_m` of the planned extraction
// point and the needle was pulled out (extracted).
bool stitch_succeeded(const Vec3& exit_point, const Vec3& planned_extraction, bool extracted, double tolerance_m);

}  // namespace suture
