#include "pipeline/analysis_settings.h"

#include <gtest/gtest.h>

namespace pipeline {
namespace {

std::string key_of(const std::string& study, const std::vector<std::string>& overrides) {
  try {
    parse_analysis_settings(study, overrides);
  } catch (const SettingsError& e) {
    return e.key();
  }
  return "<no error>";
}

TEST(AnalysisSettings, DefaultsAreThePapersChoices) {
  const AnalysisSettings s = parse_analysis_settings("", {});
  EXPECT_EQ(s.gamma_cut, 0.5);
  EXPECT_EQ(s.mu_grid.size(), 201u);
  EXPECT_FALSE(s.slip_threshold.has_value());
  EXPECT_FALSE(s.count_adjacent);
  EXPECT_FALSE(s.allow_mixed);
  EXPECT_DOUBLE_EQ(s.slip_threshold_for(1e-6), 1e-5);
  EXPECT_EQ(s.slip_threshold_for(std::nullopt), kSlipThresholdPerForceTol * kDefaultForceTol);
}

TEST(AnalysisSettings, ReadsTheAnalysisTableAndIgnoresOtherStages) {
  const AnalysisSettings s = parse_analysis_settings(
      "[scenes]\nN = [64, 128]\n[analysis]\ngamma_cut = 1\nmu_min = 0.05\nmu_max = 0.1\n"
      "mu_step = 0.01\nslip_threshold = 1e-4\ncount_adjacent = true\n[fit]\nN_min = 32\n",
      {});
  EXPECT_EQ(s.gamma_cut, 1.0);
  EXPECT_EQ(s.mu_grid.size(), 6u);
  EXPECT_EQ(s.mu_grid[5], 0.1);
  EXPECT_EQ(s.slip_threshold, 1e-4);
  EXPECT_TRUE(s.count_adjacent);
}

TEST(AnalysisSettings, OverridesApplyInOrderAndSwitchGridKinds) {
  const AnalysisSettings s =
      parse_analysis_settings("[analysis]\nmu_list = [0.1, 0.2]\n",
                              {"analysis.mu_min=0", "mu_max=0.05", "analysis.mu_step=0.01",
                               "slip_threshold=auto", "analysis.allow_mixed=true"});
  EXPECT_FALSE(s.mu_from_list);
  EXPECT_EQ(s.mu_grid.size(), 6u);
  EXPECT_TRUE(s.allow_mixed);
  const AnalysisSettings listed = parse_analysis_settings("", {"analysis.mu_list=0.05,0.07"});
  EXPECT_TRUE(listed.mu_from_list);
  EXPECT_EQ(listed.mu_grid.size(), 2u);
}

TEST(AnalysisSettings, ErrorsNameTheKey) {
  EXPECT_EQ(key_of("[analysis]\ngama_cut = 0.5\n", {}), "analysis.gama_cut");
  EXPECT_EQ(key_of("", {"analysis.mu_step=0"}), "analysis.mu_step");
  EXPECT_EQ(key_of("", {"analysis.mu_step=fast"}), "analysis.mu_step");
  EXPECT_EQ(key_of("", {"analysis.slip_threshold=-1"}), "analysis.slip_threshold");
  EXPECT_EQ(key_of("", {"analysis.count_adjacent=1"}), "analysis.count_adjacent");
  EXPECT_EQ(key_of("", {"analysis.mu_list=[0.2,0.1]"}), "analysis.mu_list");
  EXPECT_EQ(key_of("[analysis]\nmu_list = [0.1]\nmu_step = 0.1\n", {}), "analysis.mu_list");
  EXPECT_EQ(key_of("", {"relax.force_tol=1"}), "relax.force_tol");
  EXPECT_EQ(key_of("[analysis\n", {}), "");  // a syntax error has no key
}

TEST(AnalysisSettings, FingerprintChangesWithMeasurementSettingsOnly) {
  const AnalysisSettings a = parse_analysis_settings("", {});
  EXPECT_EQ(fingerprint(a), fingerprint(parse_analysis_settings("", {"allow_mixed=true"})));
  EXPECT_EQ(fingerprint(a), fingerprint(parse_analysis_settings("", {"include_incomplete=true"})));
  EXPECT_NE(fingerprint(a), fingerprint(parse_analysis_settings("", {"gamma_cut=0.6"})));
  EXPECT_NE(fingerprint(a), fingerprint(parse_analysis_settings("", {"count_adjacent=true"})));
  EXPECT_NE(fingerprint(a), fingerprint(parse_analysis_settings("", {"mu_max=0.3"})));
}

}  // namespace
}  // namespace pipeline
