// The paired shift between two fits' headline parameters (reports/fit_summary.h), read from
// fit.json files: the error from the replicate differences when the bootstraps pair, and none,
// with the reason, when they do not.
#include "reports/fit_summary.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace reports {
namespace {

namespace fs = std::filesystem;

struct FitFile {
  double mu_c = 0.06;
  std::vector<double> replicates;  // NaN written as null
  long long seed = 1;
  std::string error_method = "run_bootstrap";
  std::string seeds = "[1, 2, 3]";
};

// Shortest exact text: the replicates read back bit for bit.
std::string exact(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

std::string json_of(const FitFile& f) {
  std::string values;
  for (const double x : f.replicates) {
    values += (values.empty() ? "" : ", ") + (std::isfinite(x) ? exact(x) : "null");
  }
  const std::string mu_c = "{\"value\": " + exact(f.mu_c) +
                           ", \"error\": 0.001, \"bootstrap_values\": [" + values + "]}";
  return "{\"format\": \"yieldscale fit\", \"settings\": {\"seed\": " + std::to_string(f.seed) +
         ", \"bootstrap\": " + std::to_string(f.replicates.size()) +
         "}, \"groups\": [{\"d\": 2, \"p_tilde\": 0.05, \"error_method\": \"" + f.error_method +
         "\", \"bootstrap_runs\": [{\"N\": 32, \"seeds\": " + f.seeds +
         "}, {\"N\": 64, \"seeds\": [1, 2]}], \"fits\": [{\"id\": \"F-none-32\", \"status\": "
         "\"converged\", \"parameters\": {\"mu_c\": " +
         mu_c + "}}], \"chosen\": {\"fit\": \"F-none-32\", \"why\": \"only fit\", " +
         "\"parameters\": {\"mu_c\": {\"value\": " + exact(f.mu_c) +
         ", \"error\": 0.001, \"systematic\": 0.0}}}}]}";
}

class PairedShiftTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ys_paired_" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  GroupFit read(const FitFile& f, const std::string& name) {
    const fs::path p = dir_ / (name + ".json");
    std::ofstream(p) << json_of(f);
    const auto groups = read_fit_summary(p);
    EXPECT_EQ(groups.size(), 1u);
    return groups.at(0);
  }
  fs::path dir_;
};

// 20 replicates: the reference's r_b and the variant's r_b + 0.002 + a small b-dependent part,
// so the differences spread far less than either fit's replicates.
FitFile reference_file() {
  FitFile f;
  for (int b = 0; b < 20; ++b) f.replicates.push_back(0.06 + 0.001 * std::sin(1.0 + b));
  return f;
}
FitFile variant_file() {
  FitFile f = reference_file();
  f.mu_c = 0.062;
  for (int b = 0; b < 20; ++b) f.replicates[b] += 0.002 + 1e-5 * (b % 5 - 2);
  return f;
}

TEST_F(PairedShiftTest, DifferencesOfPairedReplicatesGiveTheError) {
  const GroupFit ref = read(reference_file(), "ref");
  const GroupFit var = read(variant_file(), "var");
  ASSERT_NE(ref.headline(), nullptr);
  EXPECT_EQ(ref.headline()->parameter("mu_c").replicates.size(), 20u);
  const PairedShift s = paired_shift(ref, var, "mu_c");
  EXPECT_NEAR(s.shift, 0.002, 1e-9);
  EXPECT_EQ(s.pairs, 20);
  // Differences 0.002 + 1e-5 * {-2..2}, four of each: the 68% range is within [-2e-5, 2e-5],
  // so the error is at most 2e-5, and more than 0 as the differences are not all equal.
  EXPECT_GT(s.error, 0.0);
  EXPECT_LE(s.error, 2e-5 * (1 + 1e-9));  // round-off of the differences only
  EXPECT_TRUE(s.why_not.empty()) << s.why_not;
}

TEST_F(PairedShiftTest, ReplicatesMissingInEitherFitAreLeftOut) {
  FitFile v = variant_file();
  for (int b = 0; b < 5; ++b) v.replicates[b] = std::nan("");
  const PairedShift s = paired_shift(read(reference_file(), "ref"), read(v, "var"), "mu_c");
  EXPECT_EQ(s.pairs, 15);
  EXPECT_TRUE(std::isfinite(s.error));
  for (int b = 5; b < 20; ++b) v.replicates[b] = std::nan("");
  const PairedShift none = paired_shift(read(reference_file(), "ref"), read(v, "var"), "mu_c");
  EXPECT_FALSE(std::isfinite(none.error));
  EXPECT_EQ(none.why_not, "too few replicates converged in both fits");
}

TEST_F(PairedShiftTest, BootstrapsThatDoNotPairGiveNoError) {
  const GroupFit ref = read(reference_file(), "ref");
  FitFile other_runs = variant_file();
  other_runs.seeds = "[1, 2, 4]";
  FitFile other_seed = variant_file();
  other_seed.seed = 2;
  FitFile parametric = variant_file();
  parametric.error_method = "parametric_bootstrap";
  FitFile unknown_runs = variant_file();
  unknown_runs.seeds = "[]";
  for (const auto& [file, why] : std::vector<std::pair<FitFile, std::string>>{
           {other_runs, "the replicates did not draw the same packings"},
           {other_seed, "the fits' bootstrap seeds or resamples differ"},
           {parametric, "not both run-bootstrapped"},
           {unknown_runs, "the replicates did not draw the same packings"}}) {
    const PairedShift s = paired_shift(ref, read(file, "var"), "mu_c");
    EXPECT_NEAR(s.shift, 0.002, 1e-9) << why;
    EXPECT_FALSE(std::isfinite(s.error)) << why;
    EXPECT_EQ(s.why_not, why);
  }
}

}  // namespace
}  // namespace reports
