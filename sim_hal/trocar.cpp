#include "sim_hal/trocar.h"

#include <algorithm>
#include <cmath>

namespace suture::sim {

double quantize(double value, double resolution) {
  return std::round(value / resolution) * resolution;
}

void TrocarSensor::configure(const TrocarParams& params, uint64_t seed) {
  params_ = params;
  random_.seed(seed);
}

TrocarReading TrocarSensor::measure(const Vec3& force_on_tool_world,
                                    const Mat3& shaft_frame_world) {
  const Vec3 in_shaft = shaft_frame_world.transpose() * force_on_tool_world;
  TrocarReading reading;
  reading.valid = true;
  for (int axis = 0; axis < 2; ++axis) {
    // Both noise values are drawn every sample, so the stream does not depend on saturation.
    double value = in_shaft[axis] + params_.noise_sigma_n * random_.gaussian();
    if (std::abs(value) > params_.range_n) {
      value = std::clamp(value, -params_.range_n, params_.range_n);
      reading.valid = false;
    }
    reading.force[axis] = quantize(value, params_.resolution_n);
  }
  return reading;
}

}  // namespace suture::sim
