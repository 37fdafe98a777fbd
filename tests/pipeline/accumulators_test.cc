// Hand-built series with known F, gamma_ms, gamma_slip and slips, including ties at exactly mu,
// grid points never reached, a run without excursions and a single-state run.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "pipeline/mu_grid.h"
#include "pipeline/run_analysis.h"
#include "tests/pipeline/naive_reference.h"
#include "tests/pipeline/series_helpers.h"

namespace pipeline {
namespace {

using testing::measure;
using testing::Series;

// Every value below is a dyadic rational, so sums are exact and ties are exact.
Series hand_built() {
  Series s;
  const std::vector<double> mu = {0.0,   0.25, 0.5, 0.375, 0.625, 0.5,
                                  0.125, 0.5,  0.5, 0.25,  0.75,  0.0};
  for (std::size_t i = 0; i < mu.size(); ++i) {
    s.gamma.push_back(0.125 * static_cast<double>(i));  // the slip regime gamma > 0.5: i >= 5
    s.mu.push_back(mu[i]);
    s.energy.push_back(10.0 - static_cast<double>(i));  // every step releases 1
  }
  return s;
}

RunAnalysisSettings settings(bool count_adjacent = false) {
  RunAnalysisSettings r;
  r.gamma_cut = 0.5;
  r.slip_threshold = 0.01;
  r.count_adjacent = count_adjacent;
  return r;
}

const MuGrid& grid() {
  static const MuGrid g = MuGrid::list({0.25, 0.5, 0.75, 1.0});
  return g;
}

TEST(HandBuiltSeries, FractionAboveCountsTiesAsAbove) {
  const RunMeasures m = measure(hand_built(), grid(), settings());
  // Slip regime: states 5..11, mu = 0.5 0.125 0.5 0.5 0.25 0.75 0.
  EXPECT_EQ(m.fraction.n_states, 7);
  EXPECT_EQ(m.fraction.n_at_or_above, (std::vector<std::int64_t>{5, 4, 1, 0}));
}

TEST(HandBuiltSeries, GammaMsIsTheFirstStateAtOrAboveAndCensorsTheRest) {
  const RunMeasures m = measure(hand_built(), grid(), settings());
  const auto& g = m.first_reach.gamma_ms;
  EXPECT_EQ(g[0], 0.125);  // mu_1 = 0.25 exactly: a tie reaches
  EXPECT_EQ(g[1], 0.25);
  EXPECT_EQ(g[2], 1.25);
  EXPECT_TRUE(std::isnan(g[3]));  // 1.0 is never reached
  EXPECT_EQ(m.first_reach.n_reached, 3);
  EXPECT_EQ(m.first_reach.censoring_gamma, 1.375);
}

TEST(HandBuiltSeries, GammaSlipSkipsAdjacentStatesByDefault) {
  const RunMeasures m = measure(hand_built(), grid(), settings(false));
  // mu 0.25: states 5 7 8 9 10 -> only (5, 7) has an excursion: 0.25.
  // mu 0.5: states 5 7 8 10 -> (5, 7) and (8, 10): 0.25 each.
  // mu 0.75: state 10 alone -> nothing. mu 1.0: nothing.
  EXPECT_EQ(m.excursions.count, (std::vector<std::int64_t>{1, 2, 0, 0}));
  EXPECT_EQ(m.excursions.sum, (std::vector<double>{0.25, 0.5, 0.0, 0.0}));
}

TEST(HandBuiltSeries, GammaSlipCountsAdjacentStatesWhenAsked) {
  const RunMeasures m = measure(hand_built(), grid(), settings(true));
  EXPECT_EQ(m.excursions.count, (std::vector<std::int64_t>{4, 3, 0, 0}));
  EXPECT_EQ(m.excursions.sum, (std::vector<double>{0.625, 0.625, 0.0, 0.0}));
}

TEST(HandBuiltSeries, SlipsAreDropsAboveTheThreshold) {
  std::vector<Slip> events;
  const RunMeasures m = measure(hand_built(), grid(), settings(), 1 << 20, &events);
  // Drops after states 2, 4 (initial regime), 5, 8 and 10.
  ASSERT_EQ(events.size(), 5u);
  const std::vector<std::int64_t> states = {3, 5, 6, 9, 11};
  const std::vector<double> drops = {0.125, 0.125, 0.375, 0.25, 0.75};
  for (std::size_t i = 0; i < events.size(); ++i) {
    EXPECT_EQ(events[i].state, states[i]);
    EXPECT_EQ(events[i].stress_drop, drops[i]);
    EXPECT_EQ(events[i].gamma, 0.125 * static_cast<double>(states[i]));
    EXPECT_EQ(events[i].energy_drop, 1.0);
    EXPECT_TRUE(std::isnan(events[i].contacts_changed));
  }
  // The slip from state 4 (gamma = 0.5, not > 0.5) is not in the slip regime.
  EXPECT_EQ(m.slips.n_slips, 3);
  EXPECT_EQ(m.slips.sum_stress_drop, 1.375);
  EXPECT_EQ(m.slips.n_energy, 3);
  EXPECT_EQ(m.slips.sum_energy_drop, 3.0);
  EXPECT_EQ(m.slips.n_contacts, 0);
  EXPECT_EQ(m.slips.strain_span, 1.375 - 0.625);
  std::int64_t histogram_total = 0;
  for (const auto c : m.slips.histogram) histogram_total += c;
  EXPECT_EQ(histogram_total, 3);
}

TEST(HandBuiltSeries, ADropAtTheThresholdIsNotASlip) {
  Series s;
  s.gamma = {0.0, 1.0, 2.0};
  s.mu = {0.5, 0.25, 0.0};
  RunAnalysisSettings r = settings();
  r.slip_threshold = 0.25;  // both drops are exactly 0.25
  std::vector<Slip> events;
  measure(s, grid(), r, 1 << 20, &events);
  EXPECT_TRUE(events.empty());
}

TEST(HandBuiltSeries, BlocksOfAnySizeGiveTheSameResult) {
  const Series s = hand_built();
  const RunMeasures whole = measure(s, grid(), settings());
  for (std::size_t block = 1; block <= s.gamma.size(); ++block) {
    std::vector<Slip> events;
    const RunMeasures m = measure(s, grid(), settings(), block, &events);
    EXPECT_EQ(m.fraction, whole.fraction) << block;
    EXPECT_EQ(m.excursions.count, whole.excursions.count) << block;
    EXPECT_EQ(m.excursions.sum, whole.excursions.sum) << block;
    EXPECT_EQ(m.slips.n_slips, whole.slips.n_slips) << block;
    EXPECT_EQ(m.slips.strain_span, whole.slips.strain_span) << block;
    EXPECT_EQ(events.size(), 5u) << block;
  }
}

TEST(HandBuiltSeries, ARunWithoutExcursionsHasNoGammaSlip) {
  // mu rises monotonically through the slip regime: every successive pair is adjacent.
  Series s;
  for (int i = 0; i < 8; ++i) {
    s.gamma.push_back(0.25 * i);
    s.mu.push_back(0.125 * i);
  }
  const RunMeasures m = measure(s, grid(), settings(false));
  EXPECT_EQ(m.excursions.count, (std::vector<std::int64_t>{0, 0, 0, 0}));
  const RunMeasures adjacent = measure(s, grid(), settings(true));
  // States 3..7 (gamma > 0.5) have mu 0.375..0.875.
  EXPECT_EQ(adjacent.excursions.count, (std::vector<std::int64_t>{4, 3, 1, 0}));
  EXPECT_EQ(m.slips.n_slips, 0);
}

TEST(HandBuiltSeries, ASingleStateRun) {
  Series s;
  s.gamma = {0.0};
  s.mu = {0.3};
  std::vector<Slip> events;
  const RunMeasures m = measure(s, grid(), settings(), 1 << 20, &events);
  EXPECT_EQ(m.n_states, 1);
  EXPECT_EQ(m.fraction.n_states, 0);
  EXPECT_EQ(m.first_reach.n_reached, 1);
  EXPECT_EQ(m.first_reach.gamma_ms[0], 0.0);
  EXPECT_TRUE(std::isnan(m.first_reach.gamma_ms[1]));
  EXPECT_EQ(m.first_reach.censoring_gamma, 0.0);
  EXPECT_EQ(m.excursions.count, (std::vector<std::int64_t>{0, 0, 0, 0}));
  EXPECT_TRUE(events.empty());
  EXPECT_EQ(m.slips.strain_span, 0.0);
}

TEST(HandBuiltSeries, ResetForgetsEverything) {
  RunAnalysis analysis(grid(), settings());
  testing::feed(analysis, hand_built(), 3);
  analysis.reset();
  testing::feed(analysis, hand_built(), 5);
  const RunMeasures again = analysis.reduce();
  const RunMeasures fresh = measure(hand_built(), grid(), settings());
  EXPECT_EQ(again.fraction, fresh.fraction);
  EXPECT_EQ(again.excursions.sum, fresh.excursions.sum);
  EXPECT_EQ(again.slips.n_slips, fresh.slips.n_slips);
  EXPECT_EQ(again.n_states, fresh.n_states);
}

TEST(ContactsAccumulator, MeansExcessContactsOverallAndPerStrainBin) {
  ContactsAccumulator contacts(0.5);
  const std::vector<double> gamma = {0.0, 0.25, 0.5, 0.75};
  const std::vector<double> z = {4.4, 4.2, 4.0, 4.6};
  const std::vector<double> z_iso = {4.0, 4.0, 0.0, 4.0};  // state 2 has no non-rattler
  StateBlock block;
  block.gamma = gamma;
  block.z = z;
  block.z_iso = z_iso;
  contacts.accumulate(block);
  const ContactStatistics s = contacts.reduce();
  EXPECT_EQ(s.n_states, 3);
  EXPECT_EQ(s.n_undefined, 1);
  EXPECT_NEAR(s.sum, 0.1 + 0.05 + 0.15, 1e-12);
  ASSERT_EQ(s.bin_count.size(), 2u);
  EXPECT_EQ(s.bin_count, (std::vector<std::int64_t>{2, 1}));
  EXPECT_NEAR(s.bin_sum[0], 0.15, 1e-12);
  EXPECT_NEAR(s.bin_sum[1], 0.15, 1e-12);
}

TEST(SlipHistogramSpec, BinsAreLogarithmicWithExactEdges) {
  SlipHistogramSpec spec;  // 1e-6 .. 1, 10 per decade
  EXPECT_EQ(spec.bins(), 60u);
  EXPECT_EQ(spec.bin(1e-7), -1);
  EXPECT_EQ(spec.bin(1e-6), 0);
  EXPECT_EQ(spec.bin(spec.edge(17)), 17);
  EXPECT_EQ(spec.bin(std::nextafter(spec.edge(17), 0.0)), 16);
  EXPECT_EQ(spec.bin(0.999), 59);
  EXPECT_EQ(spec.bin(1.0), 60);
}

}  // namespace
}  // namespace pipeline
