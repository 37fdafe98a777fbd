// Ensemble aggregation: means, standard errors from run-to-run scatter, censoring, and tables.
#include "pipeline/ensemble.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "pipeline/stats.h"
#include "pipeline/table_writer.h"
#include "tests/pipeline/test_paths.h"

namespace pipeline {
namespace {

constexpr double kTight = 1e-12;

RunResult run_with(EnsembleKey key, std::int64_t n_states, std::vector<std::int64_t> above,
                   std::vector<double> gamma_ms, std::vector<std::int64_t> count,
                   std::vector<double> sum) {
  RunResult r;
  r.info.key = key;
  r.measures.n_states = n_states;
  r.measures.fraction.n_states = n_states;
  r.measures.fraction.n_at_or_above = std::move(above);
  r.measures.first_reach.gamma_ms = std::move(gamma_ms);
  r.measures.excursions.count = std::move(count);
  r.measures.excursions.sum = std::move(sum);
  r.measures.slips.histogram.assign(SlipHistogramSpec{}.bins(), 0);
  return r;
}

TEST(Stats, MeanOverRunsAndItsStandardError) {
  const std::vector<double> x = {1.0, 2.0, 3.0, 6.0};
  const Estimate e = mean_over_runs(x);
  EXPECT_EQ(e.n, 4);
  EXPECT_DOUBLE_EQ(e.mean, 3.0);
  // sd^2 = (4 + 1 + 0 + 9) / 3
  EXPECT_NEAR(e.se, std::sqrt(14.0 / 3.0 / 4.0), kTight);
  const std::vector<double> one = {5.0};
  EXPECT_TRUE(std::isnan(mean_over_runs(one).se));  // unknown, never 0
  EXPECT_TRUE(std::isnan(mean_over_runs({}).mean));
}

TEST(Stats, PooledRatioUsesRunsAsClusters) {
  const std::vector<double> sums = {2.0, 9.0, 0.0};
  const std::vector<double> counts = {1.0, 3.0, 0.0};  // the third run does not contribute
  const Estimate e = pooled_ratio(sums, counts);
  EXPECT_EQ(e.n, 2);
  EXPECT_DOUBLE_EQ(e.mean, 11.0 / 4.0);
  const double r = 11.0 / 4.0;
  const double residual = (2.0 - r) * (2.0 - r) + (9.0 - 3.0 * r) * (9.0 - 3.0 * r);
  EXPECT_NEAR(e.se, std::sqrt(2.0 * residual) / 4.0, kTight);
}

TEST(Aggregate, GroupsByEnsembleAndAveragesOverRuns) {
  const MuGrid grid = MuGrid::list({0.1, 0.2});
  const EnsembleKey small{2, 16, 0.01};
  const EnsembleKey large{2, 64, 0.01};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<RunResult> runs = {
      run_with(large, 10, {5, 1}, {0.2, nan}, {2, 0}, {0.5, 0.0}),
      run_with(small, 10, {8, 4}, {0.1, 0.3}, {3, 1}, {0.3, 0.4}),
      run_with(small, 20, {10, 0}, {0.2, nan}, {1, 0}, {0.6, 0.0}),
  };
  const EnsembleTables t = aggregate(runs, grid, SlipHistogramSpec{});
  ASSERT_EQ(t.ensembles.size(), 2u);
  EXPECT_EQ(t.ensembles[0].key, small);  // sorted by key
  EXPECT_EQ(t.ensembles[0].n_runs, 2);
  ASSERT_EQ(t.fraction.size(), 4u);
  // small, mu = 0.1: F = mean(0.8, 0.5).
  EXPECT_EQ(t.fraction[0].mu, 0.1);
  EXPECT_DOUBLE_EQ(t.fraction[0].F.mean, 0.65);
  EXPECT_NEAR(t.fraction[0].F.se, 0.15, kTight);
  EXPECT_EQ(t.fraction[0].n_states, 30);
  // small, mu = 0.2: gamma_ms from one run, the other censored.
  EXPECT_DOUBLE_EQ(t.gamma_ms[1].strain.mean, 0.3);
  EXPECT_EQ(t.gamma_ms[1].strain.n, 1);
  EXPECT_EQ(t.gamma_ms[1].n_censored, 1);
  EXPECT_TRUE(std::isnan(t.gamma_ms[1].strain.se));
  EXPECT_EQ(t.ensembles[0].censored_mu_points, 1);
  // small, mu = 0.1: gamma_slip pooled = (0.3 + 0.6) / (3 + 1).
  EXPECT_DOUBLE_EQ(t.gamma_slip[0].strain.mean, 0.9 / 4.0);
  EXPECT_EQ(t.gamma_slip[0].n_meas, 4);
  EXPECT_EQ(t.gamma_slip[0].strain.n, 2);
  // small, mu = 0.2: only the run with a measurement contributes.
  EXPECT_DOUBLE_EQ(t.gamma_slip[1].strain.mean, 0.4);
  EXPECT_EQ(t.gamma_slip[1].strain.n, 1);
  // large, mu = 0.2: no run has gamma_slip; the row exists with NaN.
  EXPECT_EQ(t.gamma_slip[3].strain.n, 0);
  EXPECT_TRUE(std::isnan(t.gamma_slip[3].strain.mean));
  EXPECT_TRUE(t.contacts.empty());
}

TEST(Aggregate, ContactsMeanPerRunThenOverRuns) {
  const MuGrid grid = MuGrid::list({0.1});
  const EnsembleKey key{2, 16, 0.01};
  std::vector<RunResult> runs(2, run_with(key, 4, {0}, {0.0}, {0}, {0.0}));
  for (int r = 0; r < 2; ++r) {
    ContactStatistics& c = runs[static_cast<std::size_t>(r)].measures.contacts;
    runs[static_cast<std::size_t>(r)].measures.has_contacts = true;
    c.bin_width = 0.5;
    c.n_states = 4;
    c.sum = r == 0 ? 0.4 : 0.8;
    c.bin_count = {2, 2};
    c.bin_sum = {r == 0 ? 0.1 : 0.3, r == 0 ? 0.3 : 0.5};
  }
  const EnsembleTables t = aggregate(runs, grid, SlipHistogramSpec{});
  ASSERT_EQ(t.contacts.size(), 1u);
  EXPECT_DOUBLE_EQ(t.contacts[0].excess.mean, 0.15);
  EXPECT_NEAR(t.contacts[0].excess.se, 0.05, kTight);
  ASSERT_EQ(t.contacts_profile.size(), 2u);
  EXPECT_EQ(t.contacts_profile[1].gamma, 0.75);
  EXPECT_DOUBLE_EQ(t.contacts_profile[1].excess.mean, 0.2);
}

TEST(TableWriter, WritesTheDesignColumnsInOrder) {
  testing::TempDir dir;
  const MuGrid grid = MuGrid::list({0.1, 0.2});
  std::vector<RunResult> runs = {
      run_with(EnsembleKey{2, 16, 0.01}, 10, {8, 4}, {0.1, 0.3}, {3, 1}, {0.3, 0.4})};
  const auto written = write_tables(dir.path(), aggregate(runs, grid, SlipHistogramSpec{}));
  EXPECT_EQ(written, (std::vector<std::string>{"F.csv", "gamma_slip.csv", "gamma_ms.csv",
                                               "slips.csv", "slip_sizes.csv"}));
  std::ifstream f(dir / "F.csv");
  std::stringstream text;
  text << f.rdbuf();
  EXPECT_EQ(text.str(),
            "d,N,L,p_tilde,mu,F,F_se,n_runs,n_states\n"
            "2,16,4,0.01,0.1,0.8,nan,1,10\n"
            "2,16,4,0.01,0.2,0.4,nan,1,10\n");
  std::ifstream ms(dir / "gamma_ms.csv");
  std::string header;
  std::getline(ms, header);
  EXPECT_EQ(header, "d,N,L,p_tilde,mu,mean,se,n_runs,n_meas,n_censored");
  std::ifstream slip(dir / "gamma_slip.csv");
  std::getline(slip, header);
  EXPECT_EQ(header, "d,N,L,p_tilde,mu,mean,se,n_runs,n_meas");
}

}  // namespace
}  // namespace pipeline
