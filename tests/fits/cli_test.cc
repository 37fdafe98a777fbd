#include "fits/cli.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/fits/fit_test_support.h"

namespace fits {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

int run(std::vector<std::string> args) {
  args.insert(args.begin(), "fit");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  return run_fit_command(static_cast<int>(argv.size()), argv.data());
}

std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A quick study on disk: tables and per_run.h5.
std::filesystem::path write_study(const testing::TempDir& dir,
                                  SyntheticSpec spec = testing::small_spec()) {
  const auto tables = dir.path() / "tables";
  write_synthetic_study(tables, generate_run_layer(spec, 61));
  return tables;
}

const std::vector<std::string> kQuick = {"--bootstrap", "20", "--starts", "4", "--quiet"};

std::vector<std::string> with_quick(std::vector<std::string> args) {
  args.insert(args.end(), kQuick.begin(), kQuick.end());
  return args;
}

TEST(CliTest, WritesFitJsonAndMarkdown) {
  testing::TempDir dir;
  const auto tables = write_study(dir);
  const auto out = dir.path() / "fit";
  ::testing::internal::CaptureStdout();
  const int rc = run(with_quick({tables.string(), "--out", out.string()}));
  const std::string stdout_text = ::testing::internal::GetCapturedStdout();
  ASSERT_EQ(rc, 0);
  EXPECT_THAT(stdout_text, HasSubstr("mu_c="));
  const std::string text = slurp(out / "fit.json");
  const std::string md = slurp(out / "fit.md");
  EXPECT_THAT(text, Not(HasSubstr("nan")));
  EXPECT_THAT(text, Not(HasSubstr("inf\"")));
  EXPECT_THAT(md, HasSubstr("| mu_c |"));
  const nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(j["format"], "yieldscale fit");
  EXPECT_EQ(j["format_version"], 1);
  EXPECT_EQ(j["inputs"]["per_run_layer"]["present"], true);
  EXPECT_EQ(j["settings"]["bootstrap"], 20);
  ASSERT_EQ(j["groups"].size(), 1u);
  const auto& g = j["groups"][0];
  EXPECT_EQ(g["d"], 2);
  EXPECT_EQ(g["error_method"], "run_bootstrap");
  const std::vector<std::string> statuses = {"converged", "at_bound", "poor", "failed"};
  for (const auto& f : g["fits"]) {
    EXPECT_NE(std::find(statuses.begin(), statuses.end(), f["status"].get<std::string>()),
              statuses.end());
    EXPECT_FALSE(f["reason"].get<std::string>().empty());
    for (const char* p : {"mu_c", "nu", "beta_over_nu", "nu_ms", "beta_ms_over_nu_ms", "omega"}) {
      ASSERT_TRUE(f["parameters"].contains(p));
      const auto& e = f["parameters"][p];
      if (e.is_null()) continue;
      if (f["status"] == "failed") {
        EXPECT_TRUE(e["value"].is_null()) << f["id"];
      } else if (f["status"] == "converged") {
        EXPECT_TRUE(e["value"].is_number()) << f["id"] << " " << p;
        if (!e["fixed"].get<bool>()) {
          EXPECT_TRUE(e["error"].is_number()) << f["id"] << " " << p;
        }
      }
    }
  }
  const auto& chosen = g["chosen"];
  ASSERT_TRUE(chosen.is_object());
  EXPECT_TRUE(chosen["N_min"].is_number());
  EXPECT_FALSE(chosen["why"].get<std::string>().empty());
  for (const char* p : {"mu_c", "nu", "beta_over_nu", "nu_ms", "beta_ms_over_nu_ms"}) {
    EXPECT_TRUE(chosen["parameters"][p]["value"].is_number()) << p;
    EXPECT_TRUE(chosen["parameters"][p]["error"].is_number()) << p;
  }
}

TEST(CliTest, CsvTablesAloneUseTheParametricBootstrap) {
  testing::TempDir dir;
  const auto tables = write_study(dir);
  std::filesystem::remove(tables / "per_run.h5");
  std::filesystem::remove(tables / "gamma_ms.csv");
  const auto out = dir.path() / "fit";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(run(with_quick({tables.string(), "--out", out.string(), "--corrections", "none"})), 0);
  ::testing::internal::GetCapturedStdout();
  const nlohmann::json j = nlohmann::json::parse(slurp(out / "fit.json"));
  EXPECT_EQ(j["groups"][0]["error_method"], "parametric_bootstrap");
  EXPECT_EQ(j["groups"][0]["rows"].count("gamma_ms"), 0u);
}

TEST(CliTest, HelpDocumentsEveryOption) {
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(run({"--help"}), 0);
  const std::string help = ::testing::internal::GetCapturedStdout();
  for (const char* option : {"--out",
                             "--observables",
                             "--no-separate",
                             "--n-min",
                             "--min-sizes",
                             "--x-window",
                             "--window-sweep",
                             "--corrections",
                             "--omega",
                             "--omega-bounds",
                             "--nu-bounds",
                             "--beta-bounds",
                             "--f-degree",
                             "--gamma-degree",
                             "--starts",
                             "--max-chi2-per-dof",
                             "--max-iterations",
                             "--bootstrap",
                             "--bootstrap-method",
                             "--seed",
                             "--agreement-sigma",
                             "--min-runs",
                             "--max-censored-fraction",
                             "--d",
                             "--p-tilde",
                             "--quiet",
                             "--verbose"}) {
    EXPECT_THAT(help, HasSubstr(option));
  }
  EXPECT_THAT(help, HasSubstr("exit codes"));
}

TEST(CliTest, BadInputExitsWithTwoAndNamesTheProblem) {
  testing::TempDir dir;
  const auto tables = write_study(dir);
  const auto out = (dir.path() / "fit").string();
  const auto expect_bad = [&](std::vector<std::string> args, const std::string& message) {
    ::testing::internal::CaptureStderr();
    EXPECT_EQ(run(args), 2) << message;
    EXPECT_THAT(::testing::internal::GetCapturedStderr(), HasSubstr(message));
  };
  expect_bad({tables.string(), "--out", out, "--corrections", "maybe"}, "--corrections");
  expect_bad({tables.string(), "--out", out, "--observables", "F,gamma"}, "gamma");
  expect_bad({tables.string(), "--out", out, "--omega-bounds", "0,5"}, "--omega-bounds");
  expect_bad({tables.string(), "--out", out, "--n-min", "32,abc"}, "--n-min");
  expect_bad({tables.string(), "--out", out, "--f-degree", "9"}, "--f-degree");
  expect_bad({tables.string(), "--out", out, "--no-such-option"}, "no-such-option");
  expect_bad({tables.string()}, "--out");
  expect_bad({(dir.path() / "missing").string(), "--out", out}, "not a directory");
  expect_bad({tables.string(), "--out", out, "--d", "3"}, "--d");
  std::filesystem::remove(tables / "per_run.h5");
  expect_bad({tables.string(), "--out", out, "--bootstrap-method", "runs"}, "per_run.h5");
  std::ofstream(tables / "F.csv") << "d,N,mu\n2,64,0.05\n";
  expect_bad({tables.string(), "--out", out}, "F.csv");
}

TEST(CliTest, ASingleSizeIsRefused) {
  testing::TempDir dir;
  SyntheticSpec spec = testing::small_spec();
  spec.sizes = {256};
  const auto tables = write_study(dir, spec);
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(run(with_quick({tables.string(), "--out", (dir.path() / "fit").string()})), 2);
  EXPECT_THAT(::testing::internal::GetCapturedStderr(), HasSubstr("single system size"));
}

TEST(CliTest, StudyFileArraysAreAccepted) {
  testing::TempDir dir;
  const auto tables = write_study(dir);
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(run(with_quick({tables.string(), "--out", (dir.path() / "fit").string(), "--n-min",
                            "[32, 64]", "--window-sweep", "none", "--no-separate"})),
            0);
  ::testing::internal::GetCapturedStdout();
  const nlohmann::json j = nlohmann::json::parse(slurp(dir.path() / "fit" / "fit.json"));
  EXPECT_EQ(j["groups"][0]["n_min_values"], nlohmann::json::array({32, 64}));
}

}  // namespace
}  // namespace fits
