// The simulation's random numbers: xoshiro256** seeded through splitmix64. Small, fast, and the
// same numbers on every platform (std::normal_distribution is not specified bit for bit, so the
// Gaussian is our own). Used by the sensor noise and the virtual surgeons.
#pragma once

#include <cstdint>

namespace suture::sim {

// splitmix64: one step of the generator that seeds the others; also a good hash of an integer.
uint64_t splitmix64(uint64_t* state);

class Random {
 public:
  Random() = default;
  explicit Random(uint64_t seed) { this->seed(seed); }
  void seed(uint64_t seed);
  uint64_t next();
  double uniform01();                          // in (0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform01(); }
  double gaussian();                           // standard normal (Box-Muller, one of each pair cached)
  double normal(double mean, double sd) { return mean + sd * gaussian(); }
  bool chance(double probability) { return uniform01() < probability; }

 private:
  uint64_t s_[4] = {1, 2, 3, 4};
  bool have_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace suture::sim
