// The accuracy study: variants in study files (parsing, paths, errors that name the key), the
// run-by-run comparison on hand-made traces whose answers are known, and one tiny study end to
// end through `yieldscale study` and `yieldscale report`.
#include "study/accuracy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "study/study_spec.h"

namespace fs = std::filesystem;
using ::testing::HasSubstr;

namespace {

constexpr const char* kVariantStudy = R"(
[study]
name = "acc"
runs = 2
[scene]
gamma_max = 0.004
record = ["shear_strain", "stress_tensor", "p_tilde", "stress_ratio", "force_evaluations",
          "step_seconds", "step_cpu_seconds"]
[scene.prepare]
method = "fire"
force_tol = 1e-9
pressure_tol = 1e-6
[scene.output]
progress_every = 0
[sweep]
dimension = [2, 3]
N = [8, 16]
p_tilde = [0.05]
[[variant]]
name = "loose"
d_gamma = 1e-3
relax = { force_tol = 1e-4 }
[[variant]]
name = "ref"
reference = true
d_gamma = 1e-4
relax = { force_tol = 1e-8, pressure_tol = 1e-4 }
[[variant]]
name = "base"
baseline = true
d_gamma = 1e-4
[analysis]
gamma_cut = 0.001
mu_step = 0.01
[fit]
min_runs = 2
observables = "F"   # a string option: reaches `yieldscale fit` unquoted
)";

TEST(AccuracyStudySpec, VariantsMultiplyTheRunsReferenceFirst) {
  const auto spec = study::parse_study(kVariantStudy, "acc.toml");
  ASSERT_EQ(spec.variants.size(), 3u);
  EXPECT_EQ(spec.variants[0].name, "ref");  // moved first
  ASSERT_NE(spec.reference(), nullptr);
  EXPECT_EQ(spec.reference()->name, "ref");
  EXPECT_EQ(spec.dimensions, (std::vector<int>{2, 3}));
  ASSERT_EQ(spec.runs.size(), 3u * 2u * 2u * 2u);  // variants x dimensions x sizes x seeds
  EXPECT_EQ(spec.runs[0].variant, "ref");
  EXPECT_EQ(spec.runs[0].relative_path, "runs/ref/d2/p0.05/N16/seed0001.h5");  // largest N first
  std::map<std::string, int> per_variant;
  for (const auto& r : spec.runs) {
    ++per_variant[r.variant];
    if (r.variant == "loose") {
      EXPECT_EQ(r.scene.d_gamma, 1e-3);
      EXPECT_EQ(r.scene.relax.force_tol, 1e-4);
      EXPECT_EQ(r.scene.relax.pressure_tol, 5e-3);  // the scene default, not the reference's
    }
    // Every variant prepares with the study's prepare.* settings.
    EXPECT_EQ(r.scene.prepare.force_tol, 1e-9);
    EXPECT_EQ(r.relative_path.rfind("runs/" + r.variant + "/d", 0), 0u) << r.relative_path;
  }
  EXPECT_EQ(per_variant["loose"], 8);
  EXPECT_EQ(per_variant["base"], 8);
}

TEST(AccuracyStudySpec, ErrorsNameTheProblem) {
  const std::string head =
      "[study]\nruns = 1\n[scene]\ndimension = 2\n[sweep]\nN = [8]\np_tilde = [0.1]\n";
  const std::array<std::pair<std::string, const char*>, 9> cases = {{
      {head + "[[variant]]\nname = \"a\"\n", "exactly one variant must have reference = true"},
      {head + "[[variant]]\nname = \"a\"\nreference = true\n[[variant]]\nname = \"b\"\n"
              "reference = true\n",
       "exactly one"},
      {head + "[[variant]]\nname = \"a\"\nreference = true\n[[variant]]\nname = \"a\"\n",
       "duplicate 'a'"},
      {head + "[[variant]]\nname = \"../x\"\nreference = true\n", "variant[0].name"},
      {head + "[[variant]]\nname = \"a\"\nreference = true\nN = 16\n", "variant[0].N"},
      {head + "[[variant]]\nname = \"a\"\nreference = true\nrelax = { force_tol = -1 }\n",
       "relax.force_tol"},
      {"[study]\nruns = 1\n[scene]\ndimension = 2\n[sweep]\ndimension = [2, 4]\nN = [8]\n"
       "p_tilde = [0.1]\n",
       "sweep.dimension"},
      {head + "[[variant]]\nname = \"r\"\nreference = true\n[[variant]]\nname = \"v\"\n"
              "d_gamma = 1.5e-4\n",
       "must be whole multiples"},
      {head + "[[variant]]\nname = \"r\"\nreference = true\nrecord = [\"p_tilde\"]\n",
       "record must include stress_ratio"},
  }};
  for (const auto& [text, what] : cases) {
    try {
      study::parse_study(text, "bad.toml");
      ADD_FAILURE() << "accepted:\n" << text;
    } catch (const study::StudyError& e) {
      EXPECT_THAT(e.what(), HasSubstr(what)) << text;
      EXPECT_THAT(e.what(), HasSubstr("bad.toml")) << text;
    }
  }
}

// A trace on a grid of step d: mu rises with slope 1 and drops by `drop` after each strain in
// `slips` (the state at the first grid point at or after it is the first after the drop).
study::RunTrace trace(double d, int steps, const std::vector<double>& slips, double drop,
                      double force_tol = 1e-6) {
  study::RunTrace t;
  t.dimension = 2;
  t.N = 16;
  t.p_tilde = 0.05;
  t.seed = 1;
  t.d_gamma = d;
  t.force_tol = force_tol;
  t.slip_threshold = 10.0 * force_tol;
  t.complete = true;
  for (int i = 0; i <= steps; ++i) {
    const double g = i * d;
    double mu = 0.01 + g;
    for (double s : slips) {
      if (g >= s - 1e-12) mu -= drop;
    }
    t.gamma.push_back(g);
    t.mu.push_back(mu);
    t.cpu_seconds.push_back(i == 0 ? 100.0 : 0.5);  // the preparation is not counted
    t.wall_seconds.push_back(i == 0 ? 100.0 : 1.0);
    t.force_evaluations.push_back(i == 0 ? 1e6 : 10.0);
  }
  return t;
}

TEST(CompareRuns, SameTraceHasNoErrorAndLocatesEverySlip) {
  const auto ref = trace(1e-4, 1000, {0.02, 0.05, 0.08}, 0.01);
  const auto c = study::compare_runs(ref, ref);
  EXPECT_EQ(c.max_dmu_before, 0.0);
  EXPECT_EQ(c.max_dmu_all, 0.0);
  EXPECT_TRUE(std::isnan(c.gamma_diverged));
  EXPECT_EQ(c.slips_tracked, 3);
  EXPECT_EQ(c.located, 3);
  EXPECT_EQ(c.missed + c.mislocated + c.spurious, 0);
  EXPECT_NEAR(c.gamma_first_slip, 0.02, 1e-12);
  // 1000 steps of 0.5 CPU s over a strain of 0.1: 5000 s per unit strain (step 0 excluded).
  EXPECT_NEAR(c.cpu_per_strain, 5000.0, 1e-9 * 5000.0);
  EXPECT_NEAR(c.wall_per_strain, 10000.0, 1e-9 * 10000.0);
  EXPECT_NEAR(c.evals_per_strain, 1e5, 1e-9 * 1e5);
}

TEST(CompareRuns, CoarseVariantIsComparedAtItsOwnStrains) {
  // The reference at 1e-5, the variant at 1e-3 with the same curve: no error; the slip at
  // 0.0205 falls inside the variant's step (0.020, 0.021]: located.
  const auto ref = trace(1e-5, 10000, {0.0205}, 0.01);
  const auto var = trace(1e-3, 100, {0.0205}, 0.01);
  const auto c = study::compare_runs(ref, var);
  EXPECT_LT(c.max_dmu_all, 1e-12);
  EXPECT_EQ(c.located, 1);
  EXPECT_EQ(c.points_before, 21);  // strains 0 ... 0.020
  // Offset by a constant: the error before the slip is that constant.
  auto shifted = var;
  for (double& m : shifted.mu) m += 3e-4;
  EXPECT_NEAR(study::compare_runs(ref, shifted).max_dmu_before, 3e-4, 1e-12);
  EXPECT_NEAR(study::compare_runs(ref, shifted).rms_dmu_before, 3e-4, 1e-12);
}

TEST(CompareRuns, LateSlipIsMislocatedAndAbsentSlipMissed) {
  const auto ref = trace(1e-4, 1000, {0.02, 0.05}, 0.01);
  const auto late = trace(1e-4, 1000, {0.0203, 0.0503}, 0.01);  // 3 steps late
  const auto c = study::compare_runs(ref, late);
  EXPECT_NEAR(c.gamma_diverged, 0.02, 1e-9);  // 0.01 apart for three steps
  EXPECT_EQ(c.slips_tracked, 1);              // followed until the paths part
  EXPECT_EQ(c.mislocated, 1);
  EXPECT_EQ(c.located, 0);
  const auto none = trace(1e-4, 1000, {}, 0.01);
  const auto m = study::compare_runs(ref, none);
  EXPECT_EQ(m.missed, 1);
  EXPECT_EQ(m.slips, 0);
  EXPECT_EQ(m.ref_slips, 2);
}

TEST(CompareRuns, SmoothlyDecreasingBranchIsNotAPlasticEvent) {
  // mu falls steadily for 100 steps (each step a drop above threshold), then rises; the first
  // plastic event is the jump at 0.05.
  auto ref = trace(1e-4, 1000, {0.05}, 0.01);
  for (int i = 0; i <= 100; ++i) ref.mu[i] = 0.02 - 1e-4 * i;
  const auto c = study::compare_runs(ref, ref);
  EXPECT_NEAR(c.gamma_first_slip, 0.05, 1e-12);
  EXPECT_EQ(c.points_before, 500);  // strains 0 ... 0.0499
}

TEST(CompareRuns, StepsThatAreNotMultiplesAreRefused) {
  const auto a = trace(1e-4, 10, {}, 0.01);
  const auto b = trace(3e-4 / 2.0, 10, {}, 0.01);
  EXPECT_THROW(study::compare_runs(a, b), std::invalid_argument);
  auto other = a;
  other.seed = 2;
  EXPECT_THROW(study::compare_runs(a, other), std::invalid_argument);
}

std::string run_cli(const std::string& args, int* status) {
  const std::string cmd = std::string(YS_BINARY) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) out += buf.data();
  *status = pclose(pipe);
  return out;
}

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A tiny accuracy study end to end: runs, per-variant tables and fits, the comparison, the
// report with its tables and Pareto plot, and the report again from the files alone.
TEST(AccuracyStudy, EndToEndThroughTheCli) {
  const fs::path dir = fs::temp_directory_path() / ("ys_accuracy_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "acc.toml") << kVariantStudy;
  int status = 0;
  const std::string out = run_cli(
      "study " + (dir / "acc.toml").string() + " --out " + (dir / "ws").string() + " -j 2 --quiet",
      &status);
  ASSERT_EQ(status, 0) << out;
  const fs::path ws = dir / "ws";
  for (const char* v : {"ref", "loose", "base"}) {
    EXPECT_TRUE(fs::exists(ws / "tables" / v / "F.csv")) << v;
    EXPECT_TRUE(fs::exists(ws / "fit" / v / "fit.json")) << v;
  }
  const std::string runs = read(ws / "accuracy" / "runs.csv");
  // Header plus one row per non-reference run: 2 variants x 2 dimensions x 2 sizes x 2 seeds.
  EXPECT_EQ(std::count(runs.begin(), runs.end(), '\n'), 1 + 16);
  const std::string report = read(ws / "report" / "report.md");
  EXPECT_THAT(report, HasSubstr("## d = 2, p~ = 0.05"));
  EXPECT_THAT(report, HasSubstr("## d = 3, p~ = 0.05"));
  EXPECT_THAT(report, HasSubstr("## Recommended settings"));
  EXPECT_THAT(report, HasSubstr("| loose |"));
  EXPECT_THAT(report, HasSubstr("| base |"));
  EXPECT_TRUE(fs::exists(ws / "report" / "figures" / "accuracy_pareto.png"));
  EXPECT_TRUE(fs::exists(ws / "report" / "tables" / "accuracy_recommended.csv"));
  fs::remove_all(ws / "report");
  const std::string again = run_cli("report " + ws.string() + " --no-figures", &status);
  ASSERT_EQ(status, 0) << again;
  EXPECT_THAT(read(ws / "report" / "report.md"), HasSubstr("## Recommended settings"));
  fs::remove_all(dir);
}

}  // namespace
