#include "pipeline/mu_grid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

namespace pipeline {
namespace {

TEST(MuGrid, DefaultIsZeroToPointTwoInThousandths) {
  const MuGrid grid;
  ASSERT_EQ(grid.size(), 201u);
  EXPECT_EQ(grid[0], 0.0);
  EXPECT_EQ(grid[71], 0.071);  // rounded to the decimal, not 71 * 0.001
  EXPECT_EQ(grid[200], 0.2);
  EXPECT_TRUE(grid.uniform());
}

TEST(MuGrid, RangeIncludesItsEndDespiteRounding) {
  EXPECT_EQ(MuGrid::range(0.05, 0.1, 0.01).size(), 6u);
  EXPECT_EQ(MuGrid::range(0.3, 0.3, 0.1).size(), 1u);
}

TEST(MuGrid, LevelCountsGridPointsAtOrBelow) {
  const MuGrid grid = MuGrid::range(0.0, 0.2, 0.001);
  EXPECT_EQ(grid.level(-1.0), 0);
  EXPECT_EQ(grid.level(0.0), 1);  // tie
  EXPECT_EQ(grid.level(0.071), 72);
  EXPECT_EQ(grid.level(std::nextafter(0.071, 0.0)), 71);
  EXPECT_EQ(grid.level(0.2), 201);
  EXPECT_EQ(grid.level(1e300), 201);
  EXPECT_EQ(grid.level(-1e300), 0);
  EXPECT_EQ(grid.level(INFINITY), 201);
}

TEST(MuGrid, FastLevelEqualsBinarySearchOnEveryGridValueAndNeighbour) {
  std::mt19937_64 random(7);
  for (int trial = 0; trial < 20; ++trial) {
    std::uniform_real_distribution<double> start(-0.5, 0.5);
    std::uniform_real_distribution<double> step(1e-4, 0.05);
    const MuGrid grid = MuGrid::range(start(random), 0.6, step(random));
    const MuGrid listed = MuGrid::list({grid.values().begin(), grid.values().end()});
    for (const double mu : grid.values()) {
      for (const double x : {mu, std::nextafter(mu, -1.0), std::nextafter(mu, 1.0)}) {
        const auto expected = static_cast<std::int32_t>(
            std::upper_bound(grid.values().begin(), grid.values().end(), x) -
            grid.values().begin());
        ASSERT_EQ(grid.level(x), expected);
        ASSERT_EQ(listed.level(x), expected);
      }
    }
  }
}

TEST(MuGrid, NonUniformListUsesSearch) {
  const MuGrid grid = MuGrid::list({0.01, 0.05, 0.06, 0.2});
  EXPECT_FALSE(grid.uniform());
  EXPECT_EQ(grid.level(0.05), 2);
  EXPECT_EQ(grid.level(0.055), 2);
  EXPECT_EQ(grid.level(0.3), 4);
}

TEST(MuGrid, RejectsInvalidGrids) {
  EXPECT_THROW(MuGrid::range(0.0, 0.1, 0.0), std::invalid_argument);
  EXPECT_THROW(MuGrid::range(0.2, 0.1, 0.01), std::invalid_argument);
  EXPECT_THROW(MuGrid::range(0.0, 1.0, 1e-9), std::invalid_argument);
  EXPECT_THROW(MuGrid::list({}), std::invalid_argument);
  EXPECT_THROW(MuGrid::list({0.1, 0.1}), std::invalid_argument);
  EXPECT_THROW(MuGrid::list({0.1, NAN}), std::invalid_argument);
}

}  // namespace
}  // namespace pipeline
