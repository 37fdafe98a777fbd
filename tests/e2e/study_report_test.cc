// A tiny study end to end through the CLI: runs, tables, fit, report. The report must contain
// every table and figure and no NaN, and a second invocation must reuse everything.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

namespace {

int run(const std::string& args, std::string* out = nullptr) {
  const std::string cmd = std::string(YS_BINARY) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string text;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) text += buf.data();
  const int status = pclose(pipe);
  if (out) *out = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

constexpr const char* kTinyStudy = R"(
[study]
name = "tiny"
runs = 6
[scene]
dimension = 2
d_gamma = 1e-3
gamma_max = 1.0
record = ["shear_strain", "stress_tensor", "pressure", "p_tilde", "stress_ratio",
          "potential_energy", "packing_fraction", "relax_iterations", "force_evaluations",
          "max_force", "contact_number", "isostatic_contact_number", "rattlers"]
[scene.output]
flush_every = 200
[sweep]
N = [16, 32, 64, 128]
p_tilde = [0.05]
[analysis]
mu_min = 0.0
mu_max = 0.15
mu_step = 0.005
[fit]
bootstrap = 20
min_runs = 4
)";

TEST(StudyReport, TinyStudyGivesACompleteReportWithoutNaN) {
  const fs::path dir = fs::temp_directory_path() / ("ys_study_report_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "tiny.toml") << kTinyStudy;
  const fs::path ws = dir / "ws";
  std::string out;
  ASSERT_EQ(
      run("study " + (dir / "tiny.toml").string() + " --out " + ws.string() + " -j 2 -q", &out), 0)
      << out;
  const std::string md = read(ws / "report" / "report.md");
  for (const char* section : {"## Runs", "## Critical parameters", "## N_min comparison",
                              "## Figures", "### Beside the paper"}) {
    EXPECT_THAT(md, HasSubstr(section)) << md;
  }
  EXPECT_THAT(md, HasSubstr("commit "));
  EXPECT_THAT(md, HasSubstr("study file:"));
  const std::regex nan_re("\\bnan\\b", std::regex::icase);
  EXPECT_FALSE(std::regex_search(md, nan_re)) << md;
  for (const char* table : {"runs", "critical_parameters", "n_min_comparison"}) {
    for (const char* ext : {".csv", ".tex"}) {
      const fs::path p = ws / "report" / "tables" / (std::string(table) + ext);
      ASSERT_TRUE(fs::exists(p)) << p;
      EXPECT_FALSE(std::regex_search(read(p), nan_re)) << p;
    }
  }
  for (const char* fig :
       {"fig1ab_snapshots.png", "fig1c_traces.png", "fig2_contacts.png", "fig3_F_d2_p0.05.png",
        "fig4_gamma_slip_d2_p0.05.png", "fig5_gamma_ms_d2_p0.05.png"}) {
    const fs::path p = ws / "report" / "figures" / fig;
    EXPECT_TRUE(fs::exists(p) && fs::file_size(p) > 1000) << p;
    EXPECT_THAT(md, HasSubstr(fig));
  }
  // Re-running reuses every run and gives the same tables.
  const std::string f_before = read(ws / "tables" / "F.csv");
  ASSERT_EQ(
      run("study " + (dir / "tiny.toml").string() + " --out " + ws.string() + " -j 2 -q", &out), 0)
      << out;
  EXPECT_EQ(read(ws / "tables" / "F.csv"), f_before);
  EXPECT_THAT(out, Not(HasSubstr("done "))) << "a complete run was simulated again";
  fs::remove_all(dir);
}

}  // namespace
