#include <gtest/gtest.h>

#include <cmath>

#include "macronav/random.hpp"

using macronav::SplitMix64;

TEST(Random, SplitMix64MatchesTheReferenceStream) {
  // First outputs of SplitMix64 seeded with 0 (the published reference values).
  SplitMix64 rng(0);
  EXPECT_EQ(rng.next(), 0xE220A8397B1DCDAFULL);
  EXPECT_EQ(rng.next(), 0x6E789E6AA1B965F4ULL);
  EXPECT_EQ(rng.next(), 0x06C45D188009454FULL);
}

TEST(Random, NormalHasUnitMomentsAndConsumesTwoDraws) {
  SplitMix64 a(42), b(42);
  const int n = 200000;
  double sum = 0, sum2 = 0;
  for (int i = 0; i < n; ++i) {
    const double z = a.normal();
    ASSERT_TRUE(std::isfinite(z));
    sum += z;
    sum2 += z * z;
    b.next();
    b.next();
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 0.01);  // standard error 0.0022
  EXPECT_NEAR(var, 1.0, 0.015);  // standard error 0.0032
  EXPECT_EQ(a.next(), b.next());  // both streams advanced by exactly 2n draws
}

TEST(Random, UniformStaysInTheHalfOpenUnitInterval) {
  SplitMix64 rng(7);
  for (int i = 0; i < 100000; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
  }
}
