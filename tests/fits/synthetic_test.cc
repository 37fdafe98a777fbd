#include "fits/synthetic.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fits {
namespace {

// The small study of the other fits tests (fit_test_support.h).
SyntheticSpec small_spec() {
  SyntheticSpec spec;
  spec.sizes = {32, 64, 128, 256, 512};
  spec.runs_per_size = 60;
  spec.states_per_run = 600;
  return spec;
}

TEST(SyntheticTest, SameSeedSameLayerOtherSeedOtherLayer) {
  const SyntheticSpec spec = small_spec();
  const RunLayer a = generate_run_layer(spec, 3);
  const RunLayer b = generate_run_layer(spec, 3);
  const RunLayer c = generate_run_layer(spec, 4);
  ASSERT_EQ(a.ensembles.size(), spec.sizes.size());
  for (std::size_t e = 0; e < a.ensembles.size(); ++e) {
    EXPECT_EQ(a.ensembles[e].f_at_or_above, b.ensembles[e].f_at_or_above);
    EXPECT_EQ(a.ensembles[e].slip_sum, b.ensembles[e].slip_sum);
    EXPECT_NE(a.ensembles[e].f_at_or_above, c.ensembles[e].f_at_or_above);
  }
}

TEST(SyntheticTest, TruthFunctionsFollowTheScalingForms) {
  ScalingTruth t;
  // At mu_c without corrections F = erfc(p0) / 2 for every L.
  for (const double L : {4.0, 16.0, 64.0}) {
    EXPECT_NEAR(truth_F(t, t.mu_c, L), 0.5 * std::erfc(t.f_poly[0]), 1e-15);
    EXPECT_NEAR(truth_gamma_slip(t, t.mu_c, L),
                std::pow(L, t.beta_over_nu) * std::exp(t.slip_poly[0]), 1e-12);
  }
  // F falls from 1 to 0.
  EXPECT_GT(truth_F(t, 0.0, 16.0), 0.999);
  EXPECT_LT(truth_F(t, 0.2, 16.0), 1e-6);
  // A shift correction moves the crossing by c_s L^(-omega) in x.
  t.f_corrections.shift = 0.5;
  const double L = 16.0;
  const double dmu = -0.5 / L * std::pow(L, -1.0 / t.nu);  // x = -c_s lambda
  EXPECT_NEAR(truth_F(t, t.mu_c + dmu, L), 0.5 * std::erfc(t.f_poly[0]), 1e-12);
}

// The ensemble means match the truth: pulls (table - truth) / se pooled over sizes and seeds
// have mean 0 and unit spread. Rows of one size are correlated (shared runs), so the pooled
// mean of about 8 independent sizes per seed x 4 seeds is good to about 0.2; a bias of half a
// standard error would fail.
TEST(SyntheticTest, TableMeansMatchTheTruth) {
  const SyntheticSpec spec = small_spec();
  for (const Observable o : kAllObservables) {
    double sum = 0.0;
    double squares = 0.0;
    int n = 0;
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      const TableSet tables = tables_from_layer(generate_run_layer(spec, seed));
      for (const TableRow& row : tables.tables[static_cast<std::size_t>(index_of(o))]->rows) {
        if (!(row.se > 0.0) || row.n_runs < 10) continue;
        double truth = 0.0;
        if (o == Observable::kF) {
          truth = truth_F(spec.truth, row.mu, row.L);
          if (truth < 0.02 || truth > 0.98) continue;
        } else if (o == Observable::kGammaSlip) {
          truth = truth_gamma_slip(spec.truth, row.mu, row.L);
        } else {
          truth = truth_gamma_ms(spec.truth, row.mu, row.L);
        }
        const double pull = (row.value - truth) / row.se;
        sum += pull;
        squares += pull * pull;
        ++n;
      }
    }
    ASSERT_GT(n, 100) << observable_name(o);
    EXPECT_NEAR(sum / n, 0.0, 0.35) << observable_name(o);
    EXPECT_NEAR(std::sqrt(squares / n), 1.0, 0.3) << observable_name(o);
  }
}

TEST(SyntheticTest, CensoringIsMonotoneUpTheGrid) {
  SyntheticSpec spec = small_spec();
  spec.gamma_max = 0.15;
  const RunLayer layer = generate_run_layer(spec, 2);
  int censored = 0;
  for (const EnsembleRuns& e : layer.ensembles) {
    for (std::size_t r = 0; r < e.n_runs; ++r) {
      bool seen = false;
      for (std::size_t j = 0; j < e.grid_size(); ++j) {
        const bool nan = std::isnan(e.ms_value[r * e.grid_size() + j]);
        EXPECT_FALSE(seen && !nan) << "uncensored after censored";
        seen = seen || nan;
        censored += nan;
      }
    }
  }
  EXPECT_GT(censored, 0);
}

TEST(SyntheticTest, ExcursionCountsNeverExceedTransitions) {
  // Counts are at most the number of states at or above mu (each excursion ends at one).
  const RunLayer layer = generate_run_layer(small_spec(), 5);
  for (const EnsembleRuns& e : layer.ensembles) {
    for (std::size_t i = 0; i < e.slip_count.size(); ++i) {
      EXPECT_GE(e.slip_count[i], 0);
      EXPECT_LE(e.slip_count[i], e.f_at_or_above[i]);
      EXPECT_EQ(e.slip_count[i] == 0, e.slip_sum[i] == 0.0);
    }
  }
}

TEST(SyntheticTest, NonMonotoneTruthIsRefused) {
  SyntheticSpec spec = small_spec();
  spec.truth.f_poly = {0.0, 0.1, 1.0, 0.0};  // P' = 0.1 + 2 z changes sign
  EXPECT_THROW(generate_run_layer(spec, 1), std::invalid_argument);
}

}  // namespace
}  // namespace fits
