// Property test: the accumulators equal the naive O(states x grid) definitions on random series,
// for uniform and non-uniform grids, with ties at grid values, and for any block size.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "pipeline/mu_grid.h"
#include "pipeline/run_analysis.h"
#include "tests/pipeline/naive_reference.h"
#include "tests/pipeline/series_helpers.h"

namespace pipeline {
namespace {

using testing::Series;

// Sums of gamma_slip strains are accumulated through difference arrays (a different order of
// additions than the naive loop): agreement to this relative tolerance, counts exactly.
constexpr double kSumTolerance = 1e-10;

// A stress-ratio series like a sheared packing's: elastic loading with slips, plus noise, with a
// share of values snapped to grid points to exercise ties.
Series random_series(std::mt19937_64& random, std::size_t n, const MuGrid& grid) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.003);
  Series s;
  double mu = -0.02 + 0.04 * uniform(random);
  double energy = 1.0;
  const double d_gamma = 1.0 / static_cast<double>(std::max<std::size_t>(n / 3, 1));
  for (std::size_t i = 0; i < n; ++i) {
    s.gamma.push_back(d_gamma * static_cast<double>(i));
    mu += 0.004 * uniform(random) + noise(random);
    if (uniform(random) < 0.05) mu -= 0.05 * uniform(random);
    mu = std::min(mu, 0.25);
    double value = mu;
    if (uniform(random) < 0.2) {
      value = grid[static_cast<std::size_t>(uniform(random) * static_cast<double>(grid.size()))];
    }
    s.mu.push_back(value);
    energy += noise(random);
    s.energy.push_back(energy);
  }
  return s;
}

MuGrid random_grid(std::mt19937_64& random, bool uniform_grid) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  if (uniform_grid)
    return MuGrid::range(-0.02 + 0.03 * uniform(random), 0.2, 0.0005 + 0.01 * uniform(random));
  std::vector<double> values;
  double mu = -0.05 * uniform(random);
  const int n = 1 + static_cast<int>(uniform(random) * 80);
  for (int j = 0; j < n; ++j) {
    mu += 1e-4 + 0.01 * uniform(random) * uniform(random);
    values.push_back(mu);
  }
  return MuGrid::list(values);
}

void expect_matches_naive(const Series& s, const MuGrid& grid, const RunAnalysisSettings& r,
                          std::size_t block) {
  const std::vector<double> values(grid.values().begin(), grid.values().end());
  const testing::NaiveMeasures naive =
      testing::naive_measures(s, values, r.gamma_cut, r.count_adjacent);
  std::vector<Slip> events;
  const RunMeasures m = testing::measure(s, grid, r, block, &events);

  ASSERT_EQ(m.fraction.n_states, naive.n_slip_states);
  ASSERT_EQ(m.fraction.n_at_or_above, naive.n_at_or_above);
  for (std::size_t j = 0; j < values.size(); ++j) {
    const double fast = m.first_reach.gamma_ms[j];
    const double slow = naive.gamma_ms[j];
    ASSERT_TRUE((std::isnan(fast) && std::isnan(slow)) || fast == slow) << "mu index " << j;
    ASSERT_EQ(m.excursions.count[j], naive.slip_count[j]) << "mu index " << j;
    ASSERT_NEAR(m.excursions.sum[j], naive.slip_sum[j],
                kSumTolerance * std::max(1.0, naive.slip_sum[j]))
        << "mu index " << j;
  }
  std::int32_t reached = 0;
  for (const double g : naive.gamma_ms) reached += std::isnan(g) ? 0 : 1;
  ASSERT_EQ(m.first_reach.n_reached, reached);

  const auto slips = testing::naive_slips(s, r.slip_threshold, r.gamma_cut);
  ASSERT_EQ(events.size(), slips.size());
  std::int64_t in_regime = 0;
  double drop_sum = 0.0;
  for (std::size_t k = 0; k < slips.size(); ++k) {
    ASSERT_EQ(events[k].state, slips[k].state);
    ASSERT_EQ(events[k].stress_drop, slips[k].stress_drop);
    ASSERT_EQ(events[k].energy_drop, slips[k].energy_drop);
    if (slips[k].in_regime) {
      ++in_regime;
      drop_sum += slips[k].stress_drop;
    }
  }
  ASSERT_EQ(m.slips.n_slips, in_regime);
  ASSERT_NEAR(m.slips.sum_stress_drop, drop_sum, 1e-12 * std::max(1.0, drop_sum));
}

TEST(AccumulatorProperty, FastEqualsNaiveOnRandomSeries) {
  std::mt19937_64 random(20190101);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int trial = 0; trial < 150; ++trial) {
    const bool uniform_grid = trial % 2 == 0;
    const MuGrid grid = random_grid(random, uniform_grid);
    const auto n = static_cast<std::size_t>(1 + uniform(random) * 3000);
    const Series s = random_series(random, n, grid);
    RunAnalysisSettings r;
    r.gamma_cut = uniform(random) < 0.1 ? -1.0 : 0.5 * uniform(random) * 2.0;
    r.slip_threshold = 0.002 * uniform(random);
    r.count_adjacent = trial % 3 == 0;
    const auto block = static_cast<std::size_t>(1 + uniform(random) * 700);
    SCOPED_TRACE(::testing::Message() << "trial " << trial << " states " << n << " grid "
                                      << grid.size() << " block " << block);
    expect_matches_naive(s, grid, r, block);
  }
}

TEST(AccumulatorProperty, ChunkedEqualsWholeBitForBit) {
  std::mt19937_64 random(3);
  const MuGrid grid;
  const Series s = random_series(random, 5000, grid);
  RunAnalysisSettings r;
  const RunMeasures whole = testing::measure(s, grid, r, s.gamma.size());
  for (const std::size_t block : {1, 2, 7, 64, 999, 1000, 1001, 4999}) {
    const RunMeasures m = testing::measure(s, grid, r, block);
    EXPECT_EQ(m.fraction, whole.fraction);
    EXPECT_EQ(m.excursions.count, whole.excursions.count);
    EXPECT_EQ(m.excursions.sum, whole.excursions.sum);  // same additions in the same order
    EXPECT_EQ(m.slips.sum_stress_drop, whole.slips.sum_stress_drop);
    EXPECT_EQ(m.slips.histogram, whole.slips.histogram);
  }
}

}  // namespace
}  // namespace pipeline
