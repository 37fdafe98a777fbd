#include "fits/run_layer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "tests/fits/temp_dir.h"

namespace fits {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Hand-computed values below are exact to a few ulp.
constexpr double kExact = 1e-14;

// Three runs at two grid points, with every special case: a run without slip-regime states, a
// run without excursions at a point, censored gamma_ms.
EnsembleRuns hand_ensemble() {
  EnsembleRuns e;
  e.d = 2;
  e.N = 64;
  e.L = 8.0;
  e.p_tilde = 0.05;
  e.mu = {0.05, 0.06};
  e.n_runs = 3;
  e.f_states = {10, 20, 0};
  e.f_at_or_above = {10, 5, 20, 0, 0, 0};
  e.slip_count = {2, 0, 1, 1, 0, 3};
  e.slip_sum = {0.4, 0.0, 0.1, 0.3, 0.0, 0.9};
  e.ms_value = {0.1, kNaN, 0.2, 0.5, 0.3, kNaN};
  return e;
}

TEST(RunLayerTest, AggregatesLikeThePipeline) {
  const EnsembleRuns e = hand_ensemble();
  const std::vector<std::uint32_t> all = {0, 1, 2};
  EnsembleEstimates est;
  aggregate_runs(e, run_fractions(e), all, 0, 2, est);
  // F: runs 0 and 1 (run 2 has no states): (1, 1) and (0.5, 0).
  EXPECT_NEAR(est.f[0], 1.0, kExact);
  EXPECT_NEAR(est.f_se[0], 0.0, kExact);
  EXPECT_NEAR(est.f[1], 0.25, kExact);
  EXPECT_NEAR(est.f_se[1], 0.25, kExact);
  EXPECT_EQ(est.f_runs[1], 2);
  EXPECT_EQ(est.f_states[1], 30);
  // gamma_slip at mu_0: runs 0 and 1, R = 0.5 / 3, se^2 = 2 * 2 (1/15)^2 / 9.
  EXPECT_NEAR(est.slip[0], 0.5 / 3.0, kExact);
  EXPECT_NEAR(est.slip_se[0], std::sqrt(2.0 * 2.0 / 225.0) / 3.0, kExact);
  EXPECT_EQ(est.slip_runs[0], 2);
  EXPECT_EQ(est.slip_meas[0], 3);
  EXPECT_NEAR(est.slip[1], 0.3, kExact);
  EXPECT_NEAR(est.slip_se[1], 0.0, kExact);
  // gamma_ms: mean of 0.1, 0.2, 0.3 with se 0.1 / sqrt(3); at mu_1 one run reached.
  EXPECT_NEAR(est.ms[0], 0.2, kExact);
  EXPECT_NEAR(est.ms_se[0], 0.1 / std::sqrt(3.0), kExact);
  EXPECT_NEAR(est.ms[1], 0.5, kExact);
  EXPECT_TRUE(std::isnan(est.ms_se[1]));
  EXPECT_EQ(est.ms_censored[1], 2);
}

TEST(RunLayerTest, RepeatedPicksCountTwice) {
  const EnsembleRuns e = hand_ensemble();
  const std::vector<std::uint32_t> picks = {1, 1, 0};
  EnsembleEstimates est;
  aggregate_runs(e, run_fractions(e), picks, 1, 2, est);
  EXPECT_NEAR(est.f[1], 0.5 / 3.0, kExact);
  EXPECT_EQ(est.f_runs[1], 3);
  EXPECT_NEAR(est.slip[1], 0.3, kExact);  // run 1 twice: 0.6 / 2
  EXPECT_EQ(est.slip_runs[1], 2);
  EXPECT_EQ(est.ms_censored[1], 1);
}

TEST(RunLayerTest, TablesFromLayerHaveEveryGridPoint) {
  RunLayer layer;
  layer.ensembles.push_back(hand_ensemble());
  const TableSet tables = tables_from_layer(layer);
  for (const Observable o : kAllObservables) {
    ASSERT_TRUE(tables.tables[static_cast<std::size_t>(index_of(o))].has_value());
    EXPECT_EQ(tables.tables[static_cast<std::size_t>(index_of(o))]->rows.size(), 2u);
  }
  EXPECT_EQ(tables.tables[2]->rows[1].n_censored, 2);
  EXPECT_EQ(tables.tables[1]->rows[0].n_meas, 3);
}

TEST(RunLayerTest, FileRoundTripIsExact) {
  testing::TempDir dir;
  RunLayer layer;
  layer.ensembles.push_back(hand_ensemble());
  EnsembleRuns second = hand_ensemble();
  second.N = 128;
  second.L = std::sqrt(128.0);
  layer.ensembles.push_back(second);
  write_run_layer(dir.path() / "per_run.h5", layer);
  const RunLayer back = read_run_layer(dir.path() / "per_run.h5");
  ASSERT_EQ(back.ensembles.size(), 2u);
  const EnsembleRuns& b = back.ensembles[1];
  EXPECT_EQ(b.N, 128);
  EXPECT_DOUBLE_EQ(b.L, std::sqrt(128.0));
  EXPECT_EQ(b.mu, second.mu);
  EXPECT_EQ(b.f_states, second.f_states);
  EXPECT_EQ(b.f_at_or_above, second.f_at_or_above);
  EXPECT_EQ(b.slip_count, second.slip_count);
  EXPECT_EQ(b.slip_sum, second.slip_sum);
  for (std::size_t i = 0; i < b.ms_value.size(); ++i) {
    if (std::isnan(second.ms_value[i])) {
      EXPECT_TRUE(std::isnan(b.ms_value[i]));
    } else {
      EXPECT_EQ(b.ms_value[i], second.ms_value[i]);
    }
  }
}

TEST(RunLayerTest, NonLayerFilesAreRefusedWithTheirName) {
  testing::TempDir dir;
  const auto path = dir.path() / "per_run.h5";
  std::ofstream(path) << "not hdf5";
  try {
    read_run_layer(path);
    FAIL() << "accepted a text file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("per_run.h5"), std::string::npos);
  }
}

TEST(RunLayerTest, ValidateNamesTheWrongArray) {
  EnsembleRuns e = hand_ensemble();
  e.slip_sum.pop_back();
  try {
    e.validate();
    FAIL();
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("slip_sum"), std::string::npos);
  }
}

}  // namespace
}  // namespace fits
