#include "fits/bootstrap.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "tests/fits/fit_test_support.h"

namespace fits {
namespace {

using testing::fit_with_bootstrap;
using testing::make_group;
using testing::small_spec;
using testing::spec_of;
using testing::truth_of;

// Coverage: over R noise realisations with known truth, the fraction of fits whose
// value +- error contains the truth should be about 68%. Measured with 200 realisations of
// the F fit: 62% (mu_c), 68% (nu): the percentile bootstrap is 4-8% narrower than the true
// spread, and noise in each error estimate lowers coverage a little more. With R = 100 the
// binomial sd is 4.7%, so [0.52, 0.80] is a 2.5-sigma band around 0.64: it fails for
// errors off by about 25% either way, not for noise.
// Under AddressSanitizer (CI's memory and UB check, about 15x slower) the statistics matter
// less than the code paths: 30 realisations (sd 8.7%) and a band widened to match.
#if defined(__SANITIZE_ADDRESS__)
constexpr int kRealisations = 30;
constexpr double kCoverageLow = 0.42;
constexpr double kCoverageHigh = 0.86;
constexpr int kJointRealisations = 12;
#else
constexpr int kRealisations = 100;
constexpr double kCoverageLow = 0.52;
constexpr double kCoverageHigh = 0.80;
constexpr int kJointRealisations = 40;
#endif
constexpr int kResamples = 40;

SyntheticSpec coverage_spec() {
  SyntheticSpec spec = small_spec();
  spec.sizes = {32, 64, 128, 256};
  spec.runs_per_size = 40;
  spec.states_per_run = 400;
  return spec;
}

struct Coverage {
  std::array<int, kNumParameters> inside{};
  std::array<int, kNumParameters> count{};
  int converged = 0;
  double fraction(Parameter p) const {
    const std::size_t i = static_cast<std::size_t>(index_of(p));
    return count[i] > 0 ? static_cast<double>(inside[i]) / count[i] : 0.0;
  }
  void add(const FitResult& r, const ScalingTruth& truth) {
    if (r.status != FitStatus::kConverged) return;
    ++converged;
    for (const Parameter p : kAllParameters) {
      if (!r[p].fitted) continue;
      const std::size_t i = static_cast<std::size_t>(index_of(p));
      ++count[i];
      inside[i] += std::fabs(r[p].value - truth_of(truth, p)) <= r[p].error;
    }
  }
};

TEST(BootstrapTest, RunBootstrapErrorsAreCalibrated) {
  const SyntheticSpec spec = coverage_spec();
  Coverage coverage;
  Coverage covariance_only;
  for (int k = 0; k < kRealisations; ++k) {
    const testing::SyntheticGroup g = make_group(spec, 1000 + static_cast<std::uint64_t>(k));
    FitResult r = fit_with_bootstrap(g, spec_of(true, false, false), kResamples);
    coverage.add(r, spec.truth);
    for (auto& e : r.parameters) e.error = e.error_covariance;
    covariance_only.add(r, spec.truth);
  }
  EXPECT_GE(coverage.converged, kRealisations * 9 / 10);
  std::printf(
      "run bootstrap 1-sigma coverage over %d fits: mu_c %.2f, nu %.2f (covariance: %.2f, %.2f)\n",
      coverage.converged, coverage.fraction(Parameter::kMuC), coverage.fraction(Parameter::kNu),
      covariance_only.fraction(Parameter::kMuC), covariance_only.fraction(Parameter::kNu));
  for (const Parameter p : {Parameter::kMuC, Parameter::kNu}) {
    EXPECT_GE(coverage.fraction(p), kCoverageLow) << parameter_name(p);
    EXPECT_LE(coverage.fraction(p), kCoverageHigh) << parameter_name(p);
  }
  // The covariance ignores the correlation of rows within runs: it covers far less.
  EXPECT_LT(covariance_only.fraction(Parameter::kMuC), 0.4);
}

TEST(BootstrapTest, JointFitErrorsAreCalibrated) {
  // kJointRealisations x 5 parameters, pooled (parameters of one fit are correlated, so the
  // effective number is nearer 100): measured 60%.
  const SyntheticSpec spec = coverage_spec();
  Coverage coverage;
  for (int k = 0; k < kJointRealisations; ++k) {
    const testing::SyntheticGroup g = make_group(spec, 2000 + static_cast<std::uint64_t>(k));
    coverage.add(fit_with_bootstrap(g, spec_of(true, true, true), 30), spec.truth);
  }
  int inside = 0;
  int count = 0;
  for (std::size_t i = 0; i < kNumParameters; ++i) {
    inside += coverage.inside[i];
    count += coverage.count[i];
  }
  ASSERT_GT(count, kJointRealisations * 4);
  const double pooled = static_cast<double>(inside) / count;
  std::printf("joint fit 1-sigma coverage, 5 parameters pooled over %d fits: %.2f\n",
              coverage.converged, pooled);
  EXPECT_GE(pooled, kCoverageLow - 0.02);
  EXPECT_LE(pooled, kCoverageHigh);
}

TEST(BootstrapTest, ParametricBootstrapIsCalibratedOnIndependentRows) {
  // CSV-only input: rows with independent Gaussian noise and exact errors, where the
  // parametric bootstrap is the right model.
  SyntheticSpec spec = coverage_spec();
  Coverage coverage;
  for (int k = 0; k < kRealisations; ++k) {
    const TableSet tables =
        generate_independent_tables(spec, 3000 + static_cast<std::uint64_t>(k), 2000.0, 0.03);
    const std::vector<Group> groups = group_tables(tables);
    const PreparedGroup group = prepare_group(groups.at(0), DataOptions{});
    const GroupStart start = find_start(group, StartOptions{});
    std::unique_ptr<CollapseProblem> problem;
    FitResult r =
        fit_collapse(group, start, spec_of(true, false, false), FitSettings{}, nullptr, &problem);
    if (problem) {
      std::vector<BootstrapTarget> targets = {{problem.get(), &r}};
      ReplicateSource source(group, BootstrapMethod::kParametric, nullptr, DataOptions{}, 5,
                             needed_rows(group, targets));
      run_bootstrap(source, targets, kResamples, FitSettings{});
    }
    EXPECT_TRUE(r.status != FitStatus::kConverged || r.error_method == "parametric_bootstrap");
    coverage.add(r, spec.truth);
  }
  std::printf("parametric bootstrap 1-sigma coverage over %d fits: mu_c %.2f, nu %.2f\n",
              coverage.converged, coverage.fraction(Parameter::kMuC),
              coverage.fraction(Parameter::kNu));
  for (const Parameter p : {Parameter::kMuC, Parameter::kNu}) {
    EXPECT_GE(coverage.fraction(p), kCoverageLow) << parameter_name(p);
    EXPECT_LE(coverage.fraction(p), kCoverageHigh) << parameter_name(p);
  }
}

TEST(BootstrapTest, ReplicatesAreDeterministic) {
  const testing::SyntheticGroup g = make_group(small_spec(), 41);
  const FitResult a = fit_with_bootstrap(g, spec_of(true, true, false), 20);
  const FitResult b = fit_with_bootstrap(g, spec_of(true, true, false), 20);
  ASSERT_EQ(a.status, FitStatus::kConverged);
  for (const Parameter p : kAllParameters) {
    if (!a[p].fitted) continue;
    EXPECT_EQ(a[p].error_bootstrap, b[p].error_bootstrap) << parameter_name(p);
  }
}

TEST(BootstrapTest, LayerThatDoesNotMatchTheTablesIsNotUsed) {
  const SyntheticSpec spec = small_spec();
  const RunLayer layer = generate_run_layer(spec, 42);
  const std::vector<Group> groups = group_tables(tables_from_layer(layer));
  // Tables from other runs than the layer's.
  const std::vector<Group> other = group_tables(tables_from_layer(generate_run_layer(spec, 43)));
  PreparedGroup group = prepare_group(other.at(0), DataOptions{});
  GroupRuns runs;
  const auto why = link_run_layer(group, layer, DataOptions{}, runs);
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("per_run.h5 gives"), std::string::npos) << *why;
  // The matching tables link, row by row.
  PreparedGroup matching = prepare_group(groups.at(0), DataOptions{});
  EXPECT_FALSE(link_run_layer(matching, layer, DataOptions{}, runs).has_value());
  EXPECT_GE(matching.rows[0].front().grid, 0);
  EXPECT_GE(matching.rows[0].front().ensemble, 0);
}

TEST(BootstrapTest, ReplicateRowsFollowTheUsabilityRules) {
  const testing::SyntheticGroup g = make_group(small_spec(), 44);
  std::array<std::vector<bool>, kNumObservables> needed;
  for (int o = 0; o < kNumObservables; ++o) {
    needed[static_cast<std::size_t>(o)].assign(g.group.rows[static_cast<std::size_t>(o)].size(),
                                               true);
  }
  ReplicateSource source(g.group, BootstrapMethod::kRuns, &g.runs, DataOptions{}, 3, needed);
  Replicate replicate;
  source.draw(0, replicate);
  for (int o = 0; o < kNumObservables; ++o) {
    const auto& rows = g.group.rows[static_cast<std::size_t>(o)];
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const double se = replicate.se[static_cast<std::size_t>(o)][r];
      if (!rows[r].usable) {
        EXPECT_TRUE(std::isnan(se));
      } else if (std::isfinite(se)) {
        EXPECT_GT(se, 0.0);  // floored, never zero
        EXPECT_TRUE(std::isfinite(replicate.value[static_cast<std::size_t>(o)][r]));
      }
    }
  }
}

// Every replicate's estimate is kept in replicate order, NaN where its fit did not converge, and
// the reported bootstrap numbers are theirs.
TEST(BootstrapTest, ReplicateEstimatesAreKeptInOrder) {
  const testing::SyntheticGroup g = make_group(coverage_spec(), 4242);
  const FitResult r = fit_with_bootstrap(g, spec_of(true, false, false), kResamples);
  ASSERT_EQ(r.status, FitStatus::kConverged) << r.reason;
  for (const Parameter p : kAllParameters) {
    const ParameterEstimate& e = r[p];
    if (!e.fitted) continue;
    ASSERT_EQ(e.bootstrap_values.size(), static_cast<std::size_t>(kResamples));
    std::vector<double> finite;
    for (const double x : e.bootstrap_values) {
      if (std::isfinite(x)) finite.push_back(x);
    }
    EXPECT_EQ(static_cast<int>(finite.size()), r.bootstrap_succeeded);
    double mean = 0.0;
    for (const double x : finite) mean += x;
    mean /= static_cast<double>(finite.size());
    // The same sums in the same order as the bootstrap's: equal but for the last bits.
    EXPECT_NEAR(mean, e.bootstrap_mean, 1e-12 * std::fabs(mean)) << parameter_name(p);
  }
}

// Two studies of the same packings give correlated estimates: differencing the replicates of
// two fits whose replicates drew the same runs measures the shift between them better than the
// two errors combined, which would treat them as independent. Here the second study is the first
// with mu_c moved by kShift, from the same random numbers (same generator seed), and both
// bootstraps use one seed. The control pairs each replicate of one fit with the next replicate of
// the other (independent draws): that spread is the errors combined.
TEST(BootstrapTest, PairedReplicatesMeasureAShiftBetweenFitsOfTheSamePackings) {
  constexpr double kShift = 2e-3;
  SyntheticSpec moved = coverage_spec();
  moved.truth.mu_c += kShift;
  const testing::SyntheticGroup a = make_group(coverage_spec(), 4343);
  const testing::SyntheticGroup b = make_group(moved, 4343);
  const FitResult ra = fit_with_bootstrap(a, spec_of(true, false, false), kResamples);
  const FitResult rb = fit_with_bootstrap(b, spec_of(true, false, false), kResamples);
  ASSERT_EQ(ra.status, FitStatus::kConverged) << ra.reason;
  ASSERT_EQ(rb.status, FitStatus::kConverged) << rb.reason;
  const auto& va = ra[Parameter::kMuC].bootstrap_values;
  const auto& vb = rb[Parameter::kMuC].bootstrap_values;
  ASSERT_EQ(va.size(), vb.size());
  const auto spread = [&](std::size_t offset) {
    std::vector<double> d;
    for (std::size_t k = 0; k < va.size(); ++k) {
      const std::size_t kb = (k + offset) % vb.size();
      if (std::isfinite(va[k]) && std::isfinite(vb[kb])) d.push_back(vb[kb] - va[k]);
    }
    EXPECT_GE(d.size(), va.size() / 2);
    std::sort(d.begin(), d.end());
    return d.empty() ? 0.0 : 0.5 * (d[d.size() * 84 / 100] - d[d.size() * 16 / 100]);
  };
  const double paired = spread(0);
  const double unpaired = spread(1);
  const double combined = std::hypot(ra[Parameter::kMuC].error, rb[Parameter::kMuC].error);
  const double shift = rb[Parameter::kMuC].value - ra[Parameter::kMuC].value;
  std::printf("mu_c shift %.3g, paired error %.2g, unpaired %.2g, errors combined %.2g\n", shift,
              paired, unpaired, combined);
  // Measured: paired 0.57 of the combined errors, unpaired 0.90. The 40 replicates
  // estimate each spread to ~15%, so 0.8 and the band [0.7, 1.4] are 2-3 sigma from the
  // measured values, and equal spreads (pairing lost) fail the first.
  EXPECT_LT(paired, 0.8 * combined);
  EXPECT_GT(unpaired, 0.7 * combined);
  EXPECT_LT(unpaired, 1.4 * combined);
  EXPECT_NEAR(shift, kShift, 3.0 * paired);
}

}  // namespace
}  // namespace fits
