// The simulation's random numbers (sim_hal/random.h): splitmix64 against its published test
// vector, reproducibility from the seed, and the moments of the uniform and normal draws.
#include <gtest/gtest.h>

#include <cmath>

#include "sim_hal/random.h"

using suture::sim::Random;

// The reference implementation (Vigna, splitmix64.c) from state 0 gives these first outputs.
TEST(Random, SplitMix64MatchesItsReferenceSequence) {
  uint64_t state = 0;
  EXPECT_EQ(suture::sim::splitmix64(&state), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(suture::sim::splitmix64(&state), 0x6E789E6AA1B965F4ull);
  EXPECT_EQ(suture::sim::splitmix64(&state), 0x06C45D188009454Full);
}

TEST(Random, TheSameSeedGivesTheSameStream) {
  Random a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.next();
    EXPECT_EQ(x, b.next());
    differs = differs || x != c.next();
  }
  EXPECT_TRUE(differs);
}

TEST(Random, UniformAndNormalDrawsHaveTheirMoments) {
  Random r(7);
  const int n = 40000;
  double su = 0.0, sum = 0.0, sq = 0.0;
  int hits = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform01();
    ASSERT_GT(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double x = r.normal(2.0, 0.5);
    sum += x;
    sq += x * x;
    hits += r.chance(0.25);
  }
  EXPECT_NEAR(su / n, 0.5, 4.0 * std::sqrt(1.0 / 12.0 / n));
  const double mean = sum / n;
  EXPECT_NEAR(mean, 2.0, 4.0 * 0.5 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sq / n - mean * mean), 0.5, 0.01);
  EXPECT_NEAR(hits / static_cast<double>(n), 0.25, 4.0 * std::sqrt(0.25 * 0.75 / n));
}
