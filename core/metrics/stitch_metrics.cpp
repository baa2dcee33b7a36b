#include "core/metrics/stitch_metrics.h"

#include <cmath>

namespace suture {

double distance_to_path(const NeedlePath& path, const Vec3& p) {
  const double planar = std::hypot(p.x(), p.z());
  const double a = std::atan2(p.z(), p.x());
  const double beta = path.sweep();
  const double travelled = 0.5 * beta + std::remainder(path.start_angle() - a - 0.5 * beta, 2.0 * M_PI);
  if (travelled >= 0.0 && travelled <= beta) return std::hypot(p.y(), planar - path.radius);
  const double to_start = (p - path.tip_position(0.0)).norm();
  const double to_end = (p - path.tip_position(1.0)).norm();
  return std::fmin(to_start, to_end);
}

void meter_reset(PhaseMeter& m) { m = PhaseMeter{}; }

void meter_sample(PhaseMeter& m, double dt, double fnt_N, double path_error_m) {
  m.elapsed_s += dt;
  m.fnt_sum += fnt_N;
  m.fnt_max = std::fmax(m.fnt_max, fnt_N);
  m.error_squared_sum += path_error_m * path_error_m;
  m.error_max = std::fmax(m.error_max, path_error_m);
  ++m.samples;
}

PhaseMetrics meter_result(const PhaseMeter& m, bool success) {
  PhaseMetrics r;
  r.time_s = m.elapsed_s;
  r.samples = m.samples;
  r.success = success;
  if (m.samples > 0) {
    r.fnt_mean_N = m.fnt_sum / m.samples;
    r.path_rms_m = std::sqrt(m.error_squared_sum / m.samples);
  }
  r.fnt_max_N = m.fnt_max;
  r.path_max_m = m.error_max;
  return r;
}

bool stitch_succeeded(const Vec3& exit_point, const Vec3& planned_extraction, bool extracted, double tolerance_m) {
  return extracted && (exit_point - planned_extraction).norm() <= tolerance_m;
}

}  // namespace suture
