#include "fits/random.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace fits {
namespace {

// 1e5 draws: the sample mean of a unit-variance deviate is within 5/sqrt(1e5) = 0.016 of the
// truth with probability 1 - 6e-7.
constexpr int kDraws = 100000;
constexpr double kMomentTolerance = 0.016;

TEST(RngTest, SameSeedAndStreamGiveTheSameSequence) {
  Rng a(42, 7);
  Rng b(42, 7);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(a.next(), b.next());
}

TEST(RngTest, StreamsAndSeedsDiffer) {
  Rng a(42, 0);
  Rng b(42, 1);
  Rng c(43, 0);
  int same_ab = 0;
  int same_ac = 0;
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t x = a.next();
    same_ab += x == b.next();
    same_ac += x == c.next();
  }
  EXPECT_EQ(same_ab, 0);
  EXPECT_EQ(same_ac, 0);
}

TEST(RngTest, KnownFirstValuesPinTheAlgorithm) {
  // Regression values: a change here changes every synthetic data set and bootstrap.
  Rng rng(1, 0);
  EXPECT_EQ(rng.next(), 17254933023648552173ULL);
  EXPECT_EQ(rng.next(), 10273995337764303472ULL);
  Rng normal(1, 0);
  EXPECT_EQ(normal.normal(), 0.71468385609368512);
}

TEST(RngTest, UniformAndBelowStayInRange) {
  Rng rng(3);
  std::vector<int> counts(7, 0);
  for (int i = 0; i < 70000; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    const std::uint64_t k = rng.below(7);
    ASSERT_LT(k, 7u);
    ++counts[k];
  }
  // Each count is 10000 +- 95 (binomial sd); 5 sd.
  for (const int c : counts) EXPECT_NEAR(c, 10000, 475);
}

TEST(RngTest, NormalHasUnitMoments) {
  Rng rng(5);
  double sum = 0.0;
  double squares = 0.0;
  for (int i = 0; i < kDraws; ++i) {
    const double x = rng.normal();
    sum += x;
    squares += x * x;
  }
  EXPECT_NEAR(sum / kDraws, 0.0, kMomentTolerance);
  // The variance estimate has sd sqrt(2 / n) = 0.0045.
  EXPECT_NEAR(squares / kDraws, 1.0, 0.025);
}

TEST(RngTest, GammaHasMeanShapeAndVarianceShape) {
  for (const double shape : {0.5, 1.0, 3.0, 40.0}) {
    Rng rng(9);
    double sum = 0.0;
    double squares = 0.0;
    for (int i = 0; i < kDraws; ++i) {
      const double x = rng.gamma(shape);
      ASSERT_GT(x, 0.0);
      sum += x;
      squares += x * x;
    }
    const double mean = sum / kDraws;
    const double variance = squares / kDraws - mean * mean;
    EXPECT_NEAR(mean, shape, 5.0 * std::sqrt(shape / kDraws)) << "shape " << shape;
    EXPECT_NEAR(variance / shape, 1.0, 0.05) << "shape " << shape;
  }
}

}  // namespace
}  // namespace fits
