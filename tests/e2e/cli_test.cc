// End-to-end tests of the yieldscale executable: exit codes and messages for bad input,
// reproducibility and kill-and-resume through the CLI, inspect on a hand-computed LAMMPS data
// file, and export -> inspect round trips.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include "sim/io/run_file.h"

namespace fs = std::filesystem;
using ::testing::HasSubstr;

namespace {

struct Result {
  int exit_code;
  std::string out;  // stdout and stderr together
};

Result run(const std::string& args) {
  const std::string cmd = std::string(YS_BINARY) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) out += buf.data();
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("ys_cli_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string scene(const std::string& body) {
    const fs::path p = dir_ / "scene.toml";
    std::ofstream(p) << body;
    return p.string();
  }
  std::string reference(const std::string& name) {
    return std::string(YS_TEST_DATA_DIR) + "/reference/" + name;
  }
  fs::path dir_;
};

constexpr const char* kSmallScene =
    "dimension = 2\nN = 32\np_tilde = 0.05\nd_gamma = 1e-3\ngamma_max = 0.3\n"
    "[output]\nflush_every = 20\nsnapshot_every = 100\n";

double json_number(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\": ([-+0-9.eE]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) ADD_FAILURE() << "no key " << key << " in\n" << json;
  return m.empty() ? 0.0 : std::stod(m[1]);
}

TEST_F(Cli, BadScenesFailBeforeAnyWorkNamingTheKey) {
  const std::array<std::pair<std::string, std::string>, 9> cases = {{
      {"dimension = 4\nN = 32\np_tilde = 0.05\n", "dimension"},
      {"dimension = 2\nN = 33\np_tilde = 0.05\n", "N"},
      {"dimension = 2\nN = 2\np_tilde = 0.05\n", "N"},
      {"dimension = 2\nN = 32\np_tilde = 0\n", "p_tilde"},
      {"dimension = 2\nN = 32\np_tilde = -1e-3\n", "p_tilde"},
      {"dimension = 2\nN = 32\np_tilde = 0.05\nd_gamma = 0\n", "d_gamma"},
      {"dimension = 2\nN = \"many\"\np_tilde = 0.05\n", "N"},
      {"dimension = 2\nN = 32\np_tilde = 0.05\np_tilda = 1\n", "p_tilda"},
      {"dimension = 2\nN = 32\np_tilde = 0.05\n[relax]\nmethod = \"conjugate_gradient\"\n",
       "relax.method"},
  }};
  for (const auto& [body, key] : cases) {
    const Result r = run("simulate --scene " + scene(body) + " --out " + (dir_ / "out").string());
    EXPECT_EQ(r.exit_code, 2) << body;
    EXPECT_THAT(r.out, HasSubstr(key)) << body;
    EXPECT_FALSE(fs::exists(dir_ / "out")) << "work started for a bad scene:\n" << body;
  }
}

TEST_F(Cli, BadOverrideAndBadFlagsExitTwo) {
  const std::string s = scene(kSmallScene);
  Result r = run("simulate --scene " + s + " --out " + dir_.string() + " --set relax.fire.dt=-1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.out, HasSubstr("relax.fire.dt"));
  r = run("simulate --scene " + s + " --out " + dir_.string() + " --set nonsense=1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.out, HasSubstr("nonsense"));
  r = run("simulate --scene " + (dir_ / "missing.toml").string() + " --out " + dir_.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.out, HasSubstr("missing.toml"));
  r = run("simulate --bogus");
  EXPECT_EQ(r.exit_code, 2);
  r = run("frobnicate");
  EXPECT_EQ(r.exit_code, 2);
}

// Same seed, same trajectory data: two runs into two folders give identical series.
TEST_F(Cli, SameSeedSameBytes) {
  const std::string s = scene(kSmallScene);
  const Result a = run("simulate -q --scene " + s + " --seed 5 --out " + (dir_ / "a").string());
  const Result b = run("simulate -q --scene " + s + " --seed 5 --out " + (dir_ / "b").string());
  ASSERT_EQ(a.exit_code, 0) << a.out;
  ASSERT_EQ(b.exit_code, 0) << b.out;
  const auto ra = sim::io::RunFileReader::open(dir_ / "a" / "d2-N32-p0.05-seed0005.h5");
  const auto rb = sim::io::RunFileReader::open(dir_ / "b" / "d2-N32-p0.05-seed0005.h5");
  ASSERT_TRUE(ra.complete());
  for (const auto& series : ra.header().series) {
    EXPECT_EQ(ra.read(series.name), rb.read(series.name)) << series.name;
  }
  EXPECT_EQ(ra.header().run_id, rb.header().run_id);
}

// A run killed with SIGKILL leaves a readable file; --resume finishes it with exactly the data
// of an uninterrupted run.
TEST_F(Cli, KillAndResumeGivesTheUninterruptedData) {
  const std::string s = scene(
      "dimension = 2\nN = 128\np_tilde = 0.05\nd_gamma = 1e-4\ngamma_max = 0.4\n"
      "[output]\nflush_every = 100\nsnapshot_every = 1000\n");
  ASSERT_EQ(run("simulate -q --scene " + s + " --out " + (dir_ / "full").string()).exit_code, 0);
  const fs::path killed = dir_ / "killed" / "d2-N128-p0.05-seed0001.h5";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(YS_BINARY, YS_BINARY, "simulate", "-q", "--scene", s.c_str(), "--out",
          (dir_ / "killed").c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill once some rows are flushed (poll the file) but long before the end.
  bool flushed = false;
  for (int i = 0; i < 400 && !flushed; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    try {
      flushed =
          fs::exists(killed) && sim::io::RunFileReader::open(killed).rows("stress_ratio") >= 300;
    } catch (const std::exception&) {
    }
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(flushed) << "run file never showed flushed rows";
  {
    const auto partial = sim::io::RunFileReader::open(killed);
    EXPECT_FALSE(partial.complete());
    EXPECT_GE(partial.rows("stress_ratio"), 300u);
    const auto full = sim::io::RunFileReader::open(dir_ / "full" / killed.filename());
    const std::size_t n = partial.rows("stress_ratio");
    EXPECT_EQ(partial.read("stress_ratio"), full.read("stress_ratio", 0, n));
  }
  const Result r = run("simulate -q --scene " + s + " --out " + (dir_ / "killed").string());
  EXPECT_EQ(r.exit_code, 2) << "a partial run needs --resume or --force";
  EXPECT_THAT(r.out, HasSubstr("--resume"));
  ASSERT_EQ(
      run("simulate -q --resume --scene " + s + " --out " + (dir_ / "killed").string()).exit_code,
      0);
  const auto a = sim::io::RunFileReader::open(dir_ / "full" / killed.filename());
  const auto b = sim::io::RunFileReader::open(killed);
  ASSERT_TRUE(b.complete());
  for (const auto& series : a.header().series) {
    EXPECT_EQ(a.steps(series.name), b.steps(series.name)) << series.name;
    EXPECT_EQ(a.read(series.name), b.read(series.name)) << series.name;
  }
  ASSERT_EQ(a.snapshot_steps(), b.snapshot_steps());
  for (std::size_t k = 0; k < a.snapshot_steps().size(); ++k) {
    EXPECT_EQ(a.read_snapshot(k).position, b.read_snapshot(k).position);
  }
}

TEST_F(Cli, RefusesAFileOfAnotherRun) {
  const std::string s = scene(kSmallScene);
  ASSERT_EQ(run("simulate -q --scene " + s + " --out " + dir_.string()).exit_code, 0);
  const Result same = run("simulate -q --scene " + s + " --out " + dir_.string());
  EXPECT_EQ(same.exit_code, 0) << "a complete run is left alone";
  const Result other =
      run("simulate -q --scene " + s + " --out " + dir_.string() + " --set d_gamma=2e-3");
  EXPECT_EQ(other.exit_code, 2);
  EXPECT_THAT(other.out, HasSubstr("different run"));
}

// Energy and stress of data/reference/hand_2d_three.data, computed by hand:
//   pair 1-2: d = (-1.1, 0), sigma 1.2, overlap 0.1, F_1 = (-0.1, 0), U = 0.005
//   pair 1-3 (across y, offset 1.5): d = (0.54, 0.72), r = 0.9, overlap 0.1,
//            F_1 = (1/0.9 - 1) d = (0.06, 0.08), U = 0.005
//   W = sum d F^T = [[0.1424, 0.0432], [0.0432, 0.0576]], V = 36
//   sigma = W / V, p = tr W / (2 V) = 1/360, mu = -sigma_xy / p = -0.432
TEST_F(Cli, InspectComputesAHandBuiltLammpsFile) {
  const Result r = run("inspect " + reference("hand_2d_three.data"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  constexpr double kTol = 1e-12;  // a few ulps of O(1) sums of O(1) terms
  EXPECT_NEAR(json_number(r.out, "energy"), 0.01, kTol);
  EXPECT_NEAR(json_number(r.out, "pressure"), 1.0 / 360.0, kTol);
  EXPECT_NEAR(json_number(r.out, "stress_ratio"), -0.432, kTol);
  EXPECT_NEAR(json_number(r.out, "offset"), 1.5, kTol);
  EXPECT_EQ(json_number(r.out, "touching_pairs"), 2);
  EXPECT_EQ(json_number(r.out, "N_r"), 3) << "every grain has fewer than d+1 contacts";
  EXPECT_THAT(r.out, HasSubstr("\"N\": 3"));
  EXPECT_THAT(r.out, HasSubstr("\"d\": 2"));
  const std::regex tensor(R"("stress_tensor": \[\s*\[\s*([-+0-9.eE]+),\s*([-+0-9.eE]+))");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.out, m, tensor));
  EXPECT_NEAR(std::stod(m[1]), 0.1424 / 36, kTol);
  EXPECT_NEAR(std::stod(m[2]), 0.0432 / 36, kTol);
}

// export -> inspect gives the same numbers as inspecting the run file itself.
TEST_F(Cli, ExportThenInspectGivesTheSameNumbers) {
  const std::string s = scene(kSmallScene);
  const Result sim = run("simulate -q --scene " + s + " --out " + dir_.string());
  ASSERT_EQ(sim.exit_code, 0) << sim.out;
  const std::string runfile = (dir_ / "d2-N32-p0.05-seed0001.h5").string();
  const Result direct = run("inspect " + runfile + " --step 300");
  ASSERT_EQ(direct.exit_code, 0) << direct.out;
  const std::string prefix = (dir_ / "final").string();
  ASSERT_EQ(run("export " + runfile + " --step 300 --out " + prefix).exit_code, 0);
  for (const std::string& file : {prefix + ".xyz", prefix + ".data"}) {
    const Result back = run("inspect " + file);
    ASSERT_EQ(back.exit_code, 0) << back.out;
    for (const char* key : {"energy", "pressure", "p_tilde", "stress_ratio", "packing_fraction",
                            "offset", "strain", "Z", "N_r", "contacts"}) {
      EXPECT_EQ(json_number(back.out, key), json_number(direct.out, key)) << file << " " << key;
    }
  }
  const Result missing = run("inspect " + runfile + " --step 7");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_THAT(missing.out, HasSubstr("no snapshot at step 7"));
}

}  // namespace

namespace {

// simulate --from starts the shear from a given configuration: step 0 is that configuration
// (already relaxed at the scene's pressure, so unchanged), its strain carries on, and the run's
// identity includes the configuration.
TEST_F(Cli, SimulateFromAGivenConfiguration) {
  const std::string s = scene(kSmallScene);
  ASSERT_EQ(run("simulate -q --scene " + s + " --out " + (dir_ / "a").string()).exit_code, 0);
  const std::string prefix = (dir_ / "start").string();
  ASSERT_EQ(run("export " + (dir_ / "a" / "d2-N32-p0.05-seed0001.h5").string() + " --out " +
                prefix + " --format lammps")
                .exit_code,
            0);
  const Result given = run("inspect " + prefix + ".data");
  const Result from = run("simulate -q --scene " + s + " --from " + prefix + ".data --out " +
                          (dir_ / "b").string() + " --set gamma_max=0.05");
  ASSERT_EQ(from.exit_code, 0) << from.out;
  const fs::path file = dir_ / "b" / "d2-N32-p0.05-seed0001.h5";
  const Result first = run("inspect " + file.string() + " --step 0");
  EXPECT_EQ(json_number(first.out, "stress_ratio"), json_number(given.out, "stress_ratio"));
  EXPECT_EQ(json_number(first.out, "strain"), 0.3) << "the box strain carries on from the file";
  const auto reader = sim::io::RunFileReader::open(file);
  const auto gamma = reader.read("shear_strain");
  EXPECT_EQ(gamma.front(), 0.0) << "recorded strain counts from the start of this run";
  EXPECT_NEAR(gamma.back(), 0.05, 1e-15);
  const auto plain = sim::io::RunFileReader::open(dir_ / "a" / "d2-N32-p0.05-seed0001.h5");
  EXPECT_NE(reader.header().run_id, plain.header().run_id);
  const Result other =
      run("simulate -q --scene " + s + " --out " + (dir_ / "b").string() + " --set gamma_max=0.05");
  EXPECT_EQ(other.exit_code, 2) << "without --from it is another run";
}

TEST_F(Cli, NewtonReportsItsLinearAlgebra) {
  const std::string s = scene(kSmallScene);
  const Result newton = run("simulate --scene " + s + " --out " + (dir_ / "n").string() +
                            " --set gamma_max=0.02 --set relax.method=newton");
  ASSERT_EQ(newton.exit_code, 0) << newton.out;
  const std::regex re(
      "newton: ([0-9]+) steps, ([0-9]+) factorisations, ([0-9]+) PCG iterations, ([0-9]+) "
      "correction columns, ([0-9]+) fallbacks \\(([0-9]+) through L-BFGS\\)");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(newton.out, m, re)) << newton.out;
  // 20 strain steps: at least one Newton step each, and a first factorisation (nothing is kept
  // from the preparation).
  EXPECT_GE(std::stoll(m[1]), 20);
  EXPECT_GE(std::stoll(m[2]), 1);
  EXPECT_LE(std::stoll(m[6]), std::stoll(m[5])) << "L-BFGS serves some of the fallbacks";
  const Result fire =
      run("simulate --scene " + s + " --out " + (dir_ / "f").string() + " --set gamma_max=0.02");
  ASSERT_EQ(fire.exit_code, 0) << fire.out;
  EXPECT_THAT(fire.out, ::testing::Not(HasSubstr("newton:")));
}

}  // namespace
