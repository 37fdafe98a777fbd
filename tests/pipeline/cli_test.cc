// `yieldscale analyze` end to end through the executable: tables from two real simulated runs,
// the summary, and the exit codes.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tests/pipeline/test_paths.h"

namespace pipeline {
namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

Result run(const std::string& arguments) {
  const std::string command = std::string(YS_BINARY) + " " + arguments + " 2>&1";
  Result result;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) result.output += buffer;
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

std::vector<std::vector<std::string>> read_csv(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream cells_text(line);
    std::string cell;
    while (std::getline(cells_text, cell, ',')) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

class AnalyzeCommand : public ::testing::Test {
 protected:
  // Two real runs of the demo scene (64 disks, 200 strain steps), simulated once for the suite.
  static void SetUpTestSuite() {
    runs_ = new testing::TempDir();
    for (const int seed : {1, 2}) {
      const Result r = run("simulate --quiet --scene " + std::string(YS_SOURCE_DIR) +
                           "/data/scenes/demo-2d.toml --seed " + std::to_string(seed) + " --out " +
                           (runs_->path() / "runs").string());
      ASSERT_EQ(r.exit_code, 0) << r.output;
    }
  }
  static void TearDownTestSuite() {
    delete runs_;
    runs_ = nullptr;
  }
  static fs::path runs() { return runs_->path() / "runs"; }

  testing::TempDir out_;

 private:
  static testing::TempDir* runs_;
};

testing::TempDir* AnalyzeCommand::runs_ = nullptr;

TEST_F(AnalyzeCommand, TablesFromTwoSimulatedRuns) {
  // The demo runs stop at gamma = 0.2: a slip regime from 0.05 keeps 150 states each.
  const Result r = run("analyze " + runs().string() + " --out " + out_.path().string() +
                       " --set analysis.gamma_cut=0.05 --jobs 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("runs used: 2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("skipped: 0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("gamma_ms censored"), std::string::npos) << r.output;
  for (const char* name :
       {"F.csv", "gamma_slip.csv", "gamma_ms.csv", "contacts.csv", "contacts_gamma.csv",
        "slips.csv", "slip_sizes.csv", "per_run.h5", "tables.json"}) {
    EXPECT_TRUE(fs::exists(out_.path() / name)) << name;
  }
  const auto f = read_csv(out_.path() / "F.csv");
  ASSERT_EQ(f.size(), 202u);  // header + 201 mu
  EXPECT_EQ(f[0], (std::vector<std::string>{"d", "N", "L", "p_tilde", "mu", "F", "F_se", "n_runs",
                                            "n_states"}));
  double previous = 1.0;
  for (std::size_t i = 1; i < f.size(); ++i) {
    EXPECT_EQ(f[i][0], "2");
    EXPECT_EQ(f[i][1], "64");
    EXPECT_EQ(f[i][2], "8");  // L = N^(1/d)
    EXPECT_EQ(f[i][7], "2");
    EXPECT_EQ(f[i][8], "300");
    const double value = std::stod(f[i][5]);
    EXPECT_LE(value, previous);  // F falls with mu
    EXPECT_GE(value, 0.0);
    previous = value;
  }
  const auto contacts = read_csv(out_.path() / "contacts.csv");
  ASSERT_EQ(contacts.size(), 2u);
  const double excess = std::stod(contacts[1][3]);
  EXPECT_GT(excess, 0.0);  // p~ = 0.05 is well above isostaticity
  EXPECT_LT(excess, 1.0);
  EXPECT_EQ(contacts[1][5], "2");
  std::ifstream json(out_.path() / "tables.json");
  std::stringstream text;
  text << json.rdbuf();
  EXPECT_NE(text.str().find("\"gamma_cut\": 0.05"), std::string::npos);
  EXPECT_NE(text.str().find("\"run_id\""), std::string::npos);
  EXPECT_NE(text.str().find("\"git_revision\""), std::string::npos);
}

TEST_F(AnalyzeCommand, ExitCodes) {
  EXPECT_EQ(run("analyze --help").exit_code, 0);
  EXPECT_EQ(run("analyze --out " + out_.path().string()).exit_code, 2);  // no runs
  EXPECT_EQ(run("analyze " + runs().string()).exit_code, 2);             // no --out
  const Result bad_key =
      run("analyze " + runs().string() + " --out " + out_.path().string() + " --set mu_stp=1");
  EXPECT_EQ(bad_key.exit_code, 2);
  EXPECT_NE(bad_key.output.find("analysis.mu_stp"), std::string::npos) << bad_key.output;
  // A bad file next to good ones: analysed without it by default, exit 2 with --strict.
  fs::create_directories(out_.path() / "mixed");
  for (const auto& entry : fs::directory_iterator(runs())) {
    fs::copy_file(entry.path(), out_.path() / "mixed" / entry.path().filename());
  }
  std::ofstream(out_.path() / "mixed" / "broken.h5") << "not HDF5";
  const std::string inputs = (out_.path() / "mixed").string();
  const Result lenient = run("analyze " + inputs + " --out " + (out_.path() / "a").string());
  EXPECT_EQ(lenient.exit_code, 0) << lenient.output;
  EXPECT_NE(lenient.output.find("broken.h5"), std::string::npos) << lenient.output;
  const Result strict =
      run("analyze " + inputs + " --strict --out " + (out_.path() / "b").string());
  EXPECT_EQ(strict.exit_code, 2) << strict.output;
  EXPECT_NE(strict.output.find("not_hdf5"), std::string::npos) << strict.output;
  EXPECT_FALSE(fs::exists(out_.path() / "b" / "F.csv"));
}

}  // namespace
}  // namespace pipeline
