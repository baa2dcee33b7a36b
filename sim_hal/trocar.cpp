#include "sim_hal/trocar.h"

#include <algorithm>
#include <cmath>

namespace suture::sim {

namespace {

uint64_t splitmix64(uint64_t* state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t rotate_left(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

}  // namespace

void Random::seed(uint64_t seed) {
  uint64_t state = seed;
  for (uint64_t& word : s_) word = splitmix64(&state);
  have_spare_ = false;
  spare_ = 0.0;
}

uint64_t Random::next() {
  const uint64_t result = rotate_left(s_[1] * 5, 7) * 9;
  const uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotate_left(s_[3], 45);
  return result;
}

double Random::uniform01() {
  // 53 random bits, centred in their interval so the result is never exactly 0 or 1.
  return (static_cast<double>(next() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

double Random::gaussian() {
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  const double radius = std::sqrt(-2.0 * std::log(uniform01()));
  const double angle = 2.0 * M_PI * uniform01();
  spare_ = radius * std::sin(angle);
  have_spare_ = true;
  return radius * std::cos(angle);
}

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
