#include "fits/collapse_fit.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/fits/fit_test_support.h"

namespace fits {
namespace {

using testing::fit_with_bootstrap;
using testing::make_group;
using testing::small_spec;
using testing::spec_of;
using testing::truth_of;

// Truth recovery: |fit - truth| <= 3 sigma (bootstrap over runs). The errors are calibrated
// (bootstrap_test: 1-sigma coverage 60-68%), so 3 sigma fails with probability ~0.3% per
// parameter; the seeds are fixed, so a pass is a pass. The errors themselves must be small
// enough to mean something: below the differences the paper resolves (mu_c moves by 0.01-0.04
// across p~, nu_slip differs by 0.3 between 2D and 3D), so a huge error bar cannot pass.
constexpr double kPulls = 3.0;
constexpr double kMaxMuError = 0.005;    // 8% of mu_c (separate strain fits: ~0.004)
constexpr double kMaxNuRelative = 0.15;  // nu, nu_ms
constexpr int kResamples = 60;           // error estimates good to about 10%

void expect_recovered(const FitResult& r, const ScalingTruth& truth, double pulls = kPulls) {
  for (const Parameter p : kAllParameters) {
    const ParameterEstimate& e = r[p];
    if (!e.fitted) continue;
    ASSERT_TRUE(std::isfinite(e.value)) << parameter_name(p);
    ASSERT_TRUE(std::isfinite(e.error) && e.error > 0.0) << parameter_name(p);
    EXPECT_LE(std::fabs(e.value - truth_of(truth, p)), pulls * e.error)
        << parameter_name(p) << " = " << e.value << " +- " << e.error << ", truth "
        << truth_of(truth, p) << " (" << r.spec.id() << ")";
  }
  if (r[Parameter::kMuC].fitted) {
    EXPECT_LT(r[Parameter::kMuC].error, kMaxMuError);
  }
  if (r[Parameter::kNu].fitted) {
    EXPECT_LT(r[Parameter::kNu].error / truth.nu, kMaxNuRelative);
  }
  if (r[Parameter::kNuMs].fitted) {
    EXPECT_LT(r[Parameter::kNuMs].error / truth.nu_ms, kMaxNuRelative);
  }
}

// Every number a fit reports is finite, or the fit says why not.
void expect_honest(const FitResult& r) {
  EXPECT_FALSE(r.reason.empty());
  if (r.status == FitStatus::kFailed) return;
  EXPECT_TRUE(std::isfinite(r.chi2)) << r.spec.id();
  EXPECT_TRUE(std::isfinite(r.chi2_per_dof)) << r.spec.id();
  for (const Parameter p : kAllParameters) {
    const ParameterEstimate& e = r[p];
    if (!e.fitted) continue;
    EXPECT_TRUE(std::isfinite(e.value)) << parameter_name(p) << " " << r.spec.id();
    if (!e.at_bound) {
      EXPECT_TRUE(std::isfinite(e.error)) << parameter_name(p) << " " << r.spec.id();
    }
  }
}

TEST(CollapseFitTest, RecoversTheTruthFromEachObservableAndJointly) {
  const SyntheticSpec spec = small_spec();
  const testing::SyntheticGroup g = make_group(spec, 21);
  for (const auto& s : {spec_of(true, false, false), spec_of(false, true, false),
                        spec_of(false, false, true), spec_of(true, true, true)}) {
    const FitResult r = fit_with_bootstrap(g, s, kResamples);
    ASSERT_EQ(r.status, FitStatus::kConverged) << s.id() << ": " << r.reason;
    EXPECT_EQ(r.error_method, "run_bootstrap");
    EXPECT_EQ(r.bootstrap_succeeded, kResamples);
    expect_recovered(r, spec.truth);
    // Correlated rows: the covariance error is smaller than the bootstrap's (by 3-7x here),
    // which is why the bootstrap is the reported error.
    EXPECT_LT(r[Parameter::kMuC].error_covariance, r[Parameter::kMuC].error);
  }
}

TEST(CollapseFitTest, JointFitSharesParametersAndAgreesAcrossStarts) {
  const testing::SyntheticGroup g = make_group(small_spec(), 22);
  const FitResult r =
      fit_collapse(g.group, g.start, spec_of(true, true, true), FitSettings{}, nullptr, nullptr);
  ASSERT_EQ(r.status, FitStatus::kConverged) << r.reason;
  EXPECT_TRUE(r[Parameter::kNu].fitted);
  EXPECT_TRUE(r[Parameter::kNuMs].fitted);
  EXPECT_FALSE(r[Parameter::kOmega].fitted);
  EXPECT_GT(r.n_points[0], 0);
  EXPECT_GT(r.n_points[1], 0);
  EXPECT_GT(r.n_points[2], 0);
  EXPECT_EQ(r.starts, FitSettings{}.n_starts);
  // Without corrections the landscape has one minimum: most starts find it.
  EXPECT_GE(r.starts_agreed, r.starts / 2);
  EXPECT_NEAR(r.chi2_per_dof, 1.0, 0.6);
  EXPECT_EQ(r.dof, r.n_points[0] + r.n_points[1] + r.n_points[2] - r.n_free);
}

TEST(CollapseFitTest, DifferentGridsPerSizeAndMissingPoints) {
  SyntheticSpec spec = small_spec();
  for (std::size_t i = 0; i < spec.sizes.size(); ++i) {
    std::vector<double> grid;
    const double step = 0.0015 + 0.0005 * static_cast<double>(i);  // a grid of its own
    for (double mu = 0.001 * static_cast<double>(i); mu < 0.14; mu += step) {
      if (static_cast<int>(mu / step) % 7 != 3) grid.push_back(mu);  // with gaps
    }
    spec.grids.push_back(grid);
  }
  const testing::SyntheticGroup g = make_group(spec, 23);
  const FitResult r = fit_with_bootstrap(g, spec_of(true, true, true), kResamples);
  ASSERT_EQ(r.status, FitStatus::kConverged) << r.reason;
  expect_recovered(r, spec.truth);
}

TEST(CollapseFitTest, FittedCorrectionsRecoverStrongCorrections) {
  SyntheticSpec spec = small_spec();
  spec.sizes = {32, 64, 128, 256, 512, 1024};
  for (auto* c :
       {&spec.truth.f_corrections, &spec.truth.slip_corrections, &spec.truth.ms_corrections}) {
    c->shift = 1.0;  // at N = 32 the crossing moves by 1.5 transition widths
    c->width = 1.0;
    c->amplitude = 0.5;
  }
  const testing::SyntheticGroup g = make_group(spec, 1);
  const FitResult plain = fit_with_bootstrap(g, spec_of(true, true, true), 0);
  EXPECT_EQ(plain.status, FitStatus::kPoor) << "uncorrected: " << plain.reason;
  EXPECT_GT(plain.chi2_per_dof, 3.0);
  const FitResult corrected =
      fit_with_bootstrap(g, spec_of(true, true, true, Corrections::kFitted), kResamples);
  ASSERT_EQ(corrected.status, FitStatus::kConverged) << corrected.reason;
  expect_recovered(corrected, spec.truth);
  EXPECT_TRUE(corrected[Parameter::kOmega].fitted);
}

TEST(CollapseFitTest, UnresolvedCorrectionsEndAtABoundNotAsANumber) {
  // No corrections in the data: omega has nothing to fit and runs to a bound.
  const testing::SyntheticGroup g = make_group(small_spec(), 24);
  const FitResult r =
      fit_with_bootstrap(g, spec_of(true, false, false, Corrections::kFitted), kResamples);
  expect_honest(r);
  if (r.status == FitStatus::kAtBound) {
    EXPECT_TRUE(r[Parameter::kOmega].at_bound);
    EXPECT_TRUE(std::isnan(r[Parameter::kOmega].error));
    EXPECT_NE(r.reason.find("omega"), std::string::npos);
  } else {
    // Or omega is simply undetermined: its error says so.
    EXPECT_GT(r[Parameter::kOmega].error, 0.5) << status_name(r.status) << ": " << r.reason;
  }
}

TEST(CollapseFitTest, FixedOmegaIsReportedAsFixed) {
  SyntheticSpec spec = small_spec();
  spec.truth.f_corrections.shift = 0.5;
  const testing::SyntheticGroup g = make_group(spec, 25);
  FitSettings settings;
  settings.omega_fixed = 1.0;
  const FitResult r = fit_with_bootstrap(g, spec_of(true, false, false, Corrections::kFixedOmega),
                                         kResamples, settings);
  expect_honest(r);
  EXPECT_FALSE(r[Parameter::kOmega].fitted);
  EXPECT_TRUE(r[Parameter::kOmega].fixed);
  EXPECT_EQ(r[Parameter::kOmega].value, 1.0);
}

// ---- Hard cases: numerically stable and honest. --------------------------------------------

TEST(CollapseFitHardCaseTest, GridThatBarelyCoversMuC) {
  SyntheticSpec spec = small_spec();
  spec.mu_max = spec.truth.mu_c + 0.002;  // F of the small sizes never gets below about 0.5
  const testing::SyntheticGroup g = make_group(spec, 31);
  ASSERT_TRUE(g.start.ok) << (g.start.notes.empty() ? "" : g.start.notes[0]);
  for (const auto& s : {spec_of(true, false, false), spec_of(true, true, true)}) {
    const FitResult r = fit_with_bootstrap(g, s, kResamples);
    expect_honest(r);
    if (r.status == FitStatus::kConverged) expect_recovered(r, spec.truth, 4.0);
  }
}

TEST(CollapseFitHardCaseTest, FourRunsPerSize) {
  SyntheticSpec spec = small_spec();
  spec.runs_per_size = 4;
  // By default rows need 10 runs: nothing is usable, and the start says so.
  const testing::SyntheticGroup strict = make_group(spec, 32);
  EXPECT_FALSE(strict.start.ok);
  const FitResult refused = fit_collapse(strict.group, strict.start, spec_of(true, true, true),
                                         FitSettings{}, nullptr, nullptr);
  EXPECT_EQ(refused.status, FitStatus::kFailed);
  // Allowed explicitly, the fit runs and stays finite; whatever it reports is honest.
  DataOptions lenient;
  lenient.min_runs = 2;
  const testing::SyntheticGroup g = make_group(spec, 32, lenient);
  ASSERT_TRUE(g.start.ok);
  for (const auto& s : {spec_of(true, false, false), spec_of(true, true, true)}) {
    std::unique_ptr<CollapseProblem> problem;
    FitResult r = fit_collapse(g.group, g.start, s, FitSettings{}, nullptr, &problem);
    if (problem) {
      std::vector<BootstrapTarget> targets = {{problem.get(), &r}};
      ReplicateSource source(g.group, BootstrapMethod::kRuns, &g.runs, lenient, 7,
                             needed_rows(g.group, targets));
      run_bootstrap(source, targets, kResamples, FitSettings{});
    }
    check_alternatives(r);
    expect_honest(r);
    // Four runs cannot give trustworthy errors: never a confident result.
    EXPECT_NE(r.status, FitStatus::kConverged) << r.spec.id() << ": " << r.reason;
  }
}

TEST(CollapseFitHardCaseTest, ZeroErrorsAreFlooredNotInfinitelyWeighted) {
  const SyntheticSpec spec = small_spec();
  TableSet tables = tables_from_layer(generate_run_layer(spec, 33));
  int zeroed = 0;
  for (auto& t : tables.tables) {
    for (std::size_t i = 0; i < t->rows.size(); i += 5) {
      t->rows[i].se = 0.0;
      ++zeroed;
    }
  }
  const std::vector<Group> groups = group_tables(tables);
  const PreparedGroup group = prepare_group(groups.at(0), DataOptions{});
  int floored = 0;
  for (const auto& rows : group.rows) {
    for (const PreparedRow& row : rows) {
      if (row.usable) {
        EXPECT_GT(row.se, 0.0);
        EXPECT_TRUE(std::isfinite(row.se));
      }
      floored += row.floored;
    }
  }
  EXPECT_GT(floored, zeroed / 3);
  const GroupStart start = find_start(group, StartOptions{});
  ASSERT_TRUE(start.ok);
  std::unique_ptr<CollapseProblem> problem;
  FitResult r =
      fit_collapse(group, start, spec_of(true, true, true), FitSettings{}, nullptr, &problem);
  ASSERT_NE(problem, nullptr);
  std::vector<BootstrapTarget> targets = {{problem.get(), &r}};
  ReplicateSource source(group, BootstrapMethod::kParametric, nullptr, DataOptions{}, 9,
                         needed_rows(group, targets));
  run_bootstrap(source, targets, kResamples, FitSettings{});
  expect_honest(r);
  EXPECT_NE(r.status, FitStatus::kFailed) << r.reason;
  EXPECT_EQ(r.error_method, "parametric_bootstrap");
}

TEST(CollapseFitHardCaseTest, ASingleSizeIsRefused) {
  SyntheticSpec spec = small_spec();
  spec.sizes = {256};
  const testing::SyntheticGroup g = make_group(spec, 34);
  const FitResult r =
      fit_collapse(g.group, g.start, spec_of(true, true, true), FitSettings{}, nullptr, nullptr);
  EXPECT_EQ(r.status, FitStatus::kFailed);
  EXPECT_FALSE(r.has_solution);
}

TEST(CollapseFitHardCaseTest, NMinLeavingOneSizeIsRefused) {
  const testing::SyntheticGroup g = make_group(small_spec(), 35);
  const FitResult r =
      fit_collapse(g.group, g.start, spec_of(true, false, false, Corrections::kNone, 512),
                   FitSettings{}, nullptr, nullptr);
  EXPECT_EQ(r.status, FitStatus::kFailed);
  EXPECT_NE(r.reason.find("at least two"), std::string::npos) << r.reason;
  const FitResult c =
      fit_collapse(g.group, g.start, spec_of(true, false, false, Corrections::kFitted, 256),
                   FitSettings{}, nullptr, nullptr);
  EXPECT_EQ(c.status, FitStatus::kFailed);
  EXPECT_NE(c.reason.find("three sizes"), std::string::npos) << c.reason;
}

TEST(CollapseFitHardCaseTest, FlatDataIsADegenerateCollapse) {
  // F = 0.5 everywhere: nothing to collapse; no confident number may come out.
  TableSet tables;
  Table f;
  f.observable = Observable::kF;
  for (const std::int64_t n : {64, 256}) {
    for (int j = 0; j < 40; ++j) {
      TableRow row;
      row.d = 2;
      row.N = n;
      row.L = std::sqrt(static_cast<double>(n));
      row.p_tilde = 0.05;
      row.mu = 0.04 + 0.001 * j;
      row.value = 0.5;
      row.se = 0.01;
      row.n_runs = 100;
      row.n_meas = 10000;
      f.rows.push_back(row);
    }
  }
  tables.tables[0] = f;
  const std::vector<Group> groups = group_tables(tables);
  const PreparedGroup group = prepare_group(groups.at(0), DataOptions{});
  const GroupStart start = find_start(group, StartOptions{});
  const FitResult r =
      fit_collapse(group, start, spec_of(true, false, false), FitSettings{}, nullptr, nullptr);
  EXPECT_NE(r.status, FitStatus::kConverged) << r.reason;
}

}  // namespace
}  // namespace fits
