// The trocar force sensor of the simulated world (the seed paper's sensor [5]): it measures the
// two components of the tool-environment force that lie in the plane orthogonal to the
// instrument shaft, with a resolution of 0.1 N.
//
// Reading = quantize(clamp(R_shaft^T f + noise)), x and y components only, where f is the total
// force ON the tool from the environment (gripper contact + needle), world frame, and R_shaft is
// the shaft frame (z along the shaft). Noise is zero-mean Gaussian, one independent,
// deterministic stream per sensor seeded from the world seed. A reading beyond the range is
// clamped to it and flagged invalid (saturated).
//
// Part of sim_hal; used by World (sim_hal/world.h). Nothing here allocates.
#pragma once

#include "core/model/model.h"
#include "sim_hal/random.h"

#include <cstdint>

namespace suture::sim {

struct TrocarParams {
  double resolution_n = 0.1;
  double noise_sigma_n = 0.03;
  double range_n = 10.0;         // |component| above this: saturated, reading invalid
};

struct TrocarReading {
  double force[2] = {0.0, 0.0};  // N, shaft-frame x and y, quantized
  bool valid = false;
};

double quantize(double value, double resolution);

class TrocarSensor {
 public:
  void configure(const TrocarParams& params, uint64_t seed);
  // Draws the noise of one sample; call once per simulation step.
  TrocarReading measure(const Vec3& force_on_tool_world, const Mat3& shaft_frame_world);

 private:
  TrocarParams params_;
  Random random_;
};

}  // namespace suture::sim
