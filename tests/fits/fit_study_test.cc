#include "fits/fit_study.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/fits/fit_test_support.h"

namespace fits {
namespace {

using testing::small_spec;
using testing::truth_of;

FitResult fake_fit(std::int64_t n_min, double mu_c, double error, FitStatus status) {
  FitResult r;
  r.spec.observables = {true, false, false};
  r.spec.n_min = n_min;
  r.status = status;
  r.has_solution = true;
  r[Parameter::kMuC].fitted = true;
  r[Parameter::kMuC].value = mu_c;
  r[Parameter::kMuC].error = error;
  r[Parameter::kNu].fitted = true;
  r[Parameter::kNu].value = 1.1;
  r[Parameter::kNu].error = 0.05;
  return r;
}

TEST(FitStudyTest, AutomaticNMinLeavesEnoughSizes) {
  EXPECT_EQ(automatic_n_min({32, 64, 128, 256, 512}, 3), (std::vector<std::int64_t>{32, 64, 128}));
  EXPECT_EQ(automatic_n_min({32, 64}, 3), (std::vector<std::int64_t>{32}));
  EXPECT_EQ(automatic_n_min({32, 64, 128}, 2), (std::vector<std::int64_t>{32, 64}));
}

TEST(FitStudyTest, NMinRuleTakesTheSmallestNMinBeyondWhichFitsAgree) {
  // mu_c drifts until N_min = 128, then is stable within errors.
  const std::vector<FitResult> fits = {fake_fit(32, 0.070, 0.001, FitStatus::kConverged),
                                       fake_fit(64, 0.066, 0.001, FitStatus::kConverged),
                                       fake_fit(128, 0.0612, 0.001, FitStatus::kConverged),
                                       fake_fit(256, 0.0608, 0.0015, FitStatus::kConverged),
                                       fake_fit(512, 0.0615, 0.002, FitStatus::kConverged)};
  const Selection s = choose_n_min(fits, {0, 1, 2, 3, 4}, 1.0);
  ASSERT_TRUE(s.found);
  EXPECT_EQ(s.n_min, 128);
  EXPECT_TRUE(s.plateau);
  EXPECT_NE(s.why.find("N_min=32 differs"), std::string::npos) << s.why;
  EXPECT_EQ(s.variants, (std::vector<int>{2, 3, 4}));
}

TEST(FitStudyTest, NMinRuleSkipsFitsThatDidNotConverge) {
  const std::vector<FitResult> fits = {fake_fit(32, 0.061, 0.001, FitStatus::kPoor),
                                       fake_fit(64, 0.061, 0.001, FitStatus::kConverged),
                                       fake_fit(128, 0.061, 0.001, FitStatus::kFailed)};
  const Selection s = choose_n_min(fits, {0, 1, 2}, 1.0);
  ASSERT_TRUE(s.found);
  EXPECT_EQ(s.n_min, 64);
  EXPECT_FALSE(s.plateau);
  EXPECT_NE(s.why.find("did not converge"), std::string::npos) << s.why;
  const Selection none = choose_n_min({fake_fit(32, 0.06, 0.001, FitStatus::kAtBound)}, {0}, 1.0);
  EXPECT_FALSE(none.found);
}

TEST(FitStudyTest, MissingErrorsNeverCountAsAgreement) {
  std::vector<FitResult> fits = {fake_fit(32, 0.061, NAN, FitStatus::kConverged),
                                 fake_fit(64, 0.061, 0.001, FitStatus::kConverged)};
  const Selection s = choose_n_min(fits, {0, 1}, 1.0);
  EXPECT_EQ(s.n_min, 64);
}

StudyOptions quick_options() {
  StudyOptions o;
  o.bootstrap = 30;
  o.fit.n_starts = 6;
  return o;
}

TEST(FitStudyTest, GroupStudyReportsEveryFitAndAChoice) {
  const SyntheticSpec spec = small_spec();
  const RunLayer layer = generate_run_layer(spec, 51);
  const std::vector<Group> groups = group_tables(tables_from_layer(layer));
  const GroupResult r = fit_group(groups.at(0), &layer, quick_options());
  ASSERT_FALSE(r.refused) << r.refusal;
  EXPECT_EQ(r.bootstrap_method, BootstrapMethod::kRuns);
  EXPECT_EQ(r.n_min_values, (std::vector<std::int64_t>{32, 64, 128}));
  // 4 observable sets x 2 corrections x 3 N_min, plus the window sweep of the joint fits.
  EXPECT_GE(r.fits.size(), 24u);
  EXPECT_EQ(r.selections.size(), 8u);
  ASSERT_GE(r.headline, 0) << r.headline_why;
  const Selection& chosen = r.selections[static_cast<std::size_t>(r.headline)];
  EXPECT_EQ(chosen.observables, "F+gamma_slip+gamma_ms");
  const FitResult& f = r.fits[static_cast<std::size_t>(chosen.fit)];
  EXPECT_EQ(f.status, FitStatus::kConverged);
  for (const Parameter p : {Parameter::kMuC, Parameter::kNu, Parameter::kBetaOverNu,
                            Parameter::kNuMs, Parameter::kBetaMsOverNuMs}) {
    const double total =
        std::hypot(f[p].error, chosen.systematic[static_cast<std::size_t>(index_of(p))]);
    EXPECT_LE(std::fabs(f[p].value - truth_of(spec.truth, p)), 3.0 * total) << parameter_name(p);
  }
}

TEST(FitStudyTest, StrongCorrectionsPushNMinUpOrSwitchToTheCorrectedFit) {
  SyntheticSpec spec = small_spec();
  spec.sizes = {32, 64, 128, 256, 512, 1024};
  for (auto* c :
       {&spec.truth.f_corrections, &spec.truth.slip_corrections, &spec.truth.ms_corrections}) {
    c->shift = 1.0;
    c->width = 1.0;
    c->amplitude = 0.5;
  }
  const RunLayer layer = generate_run_layer(spec, 1);
  StudyOptions o = quick_options();
  o.separate = false;
  const GroupResult r = fit_group(group_tables(tables_from_layer(layer)).at(0), &layer, o);
  ASSERT_GE(r.headline, 0) << r.headline_why;
  const Selection& chosen = r.selections[static_cast<std::size_t>(r.headline)];
  // The uncorrected fits at small N_min are poor (chi2/dof ~ 20): the answer never comes from
  // N_min = 32 without corrections.
  EXPECT_FALSE(chosen.corrections == Corrections::kNone && chosen.n_min == 32) << r.headline_why;
  for (const FitResult& f : r.fits) {
    if (f.spec.corrections == Corrections::kNone && f.spec.n_min == 32 && f.spec.x_window == 3.0) {
      EXPECT_EQ(f.status, FitStatus::kPoor) << f.reason;
    }
  }
}

TEST(FitStudyTest, SingleSizeGroupIsRefused) {
  SyntheticSpec spec = small_spec();
  spec.sizes = {128};
  const RunLayer layer = generate_run_layer(spec, 52);
  const GroupResult r =
      fit_group(group_tables(tables_from_layer(layer)).at(0), &layer, quick_options());
  EXPECT_TRUE(r.refused);
  EXPECT_NE(r.refusal.find("two system sizes"), std::string::npos) << r.refusal;
  EXPECT_TRUE(r.fits.empty());
}

TEST(FitStudyTest, TooFewRunsIsRefusedNamingTheOption) {
  SyntheticSpec spec = small_spec();
  spec.runs_per_size = 4;
  const RunLayer layer = generate_run_layer(spec, 53);
  const GroupResult r =
      fit_group(group_tables(tables_from_layer(layer)).at(0), &layer, quick_options());
  EXPECT_TRUE(r.refused);
  EXPECT_NE(r.refusal.find("--min-runs"), std::string::npos) << r.refusal;
}

TEST(FitStudyTest, WithoutTheLayerTheBootstrapIsParametric) {
  const RunLayer layer = generate_run_layer(small_spec(), 54);
  StudyOptions o = quick_options();
  o.separate = false;
  o.with_corrections = false;
  const GroupResult r = fit_group(group_tables(tables_from_layer(layer)).at(0), nullptr, o);
  EXPECT_EQ(r.bootstrap_method, BootstrapMethod::kParametric);
  EXPECT_NE(r.bootstrap_note.find("per_run.h5"), std::string::npos);
}

}  // namespace
}  // namespace fits
