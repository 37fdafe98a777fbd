// Study files, workspaces, claims and the runners: parse errors name the key, sharding covers
// every run exactly once, mismatched workspaces are refused, claims exclude and die with their
// process, and concurrent or killed runners neither lose nor repeat work.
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
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "sim/io/run_file.h"
#include "study/study_spec.h"
#include "study/workspace.h"

namespace fs = std::filesystem;
using ::testing::HasSubstr;

namespace {

constexpr const char* kTinyStudy = R"(
[study]
name = "tiny"
runs = 3
[scene]
dimension = 2
d_gamma = 1e-3
gamma_max = 0.05
[scene.output]
flush_every = 10
[sweep]
N = [8, 16]
p_tilde = [0.05, 0.02]
)";

class StudyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("ys_study_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  fs::path dir_;
};

std::string run_cli(const std::string& args) {
  const std::string cmd = std::string(YS_BINARY) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) out += buf.data();
  pclose(pipe);
  return out;
}

TEST_F(StudyTest, ParsesTheSweepLargestSizesFirst) {
  const auto spec = study::parse_study(kTinyStudy, "tiny.toml");
  ASSERT_EQ(spec.runs.size(), 2u * 2u * 3u);
  EXPECT_EQ(spec.runs[0].scene.N, 16);
  EXPECT_EQ(spec.runs[0].relative_path, "runs/d2/p0.05/N16/seed0001.h5");
  std::set<std::string> ids;
  for (std::size_t i = 0; i < spec.runs.size(); ++i) {
    EXPECT_EQ(spec.runs[i].index, i);
    EXPECT_EQ(spec.runs[i].scene.seed, spec.runs[i].seed);
    ids.insert(spec.runs[i].run_id);
  }
  EXPECT_EQ(ids.size(), spec.runs.size()) << "run ids must be distinct";
}

TEST_F(StudyTest, ErrorsNameTheKey) {
  const std::array<std::pair<const char*, const char*>, 6> cases = {{
      {"[study]\nruns = 2\n[scene]\ndimension = 2\nN = 4\n[sweep]\nN = [8]\np_tilde = [0.1]\n",
       "scene.N"},
      {"[study]\nruns = 0\n[scene]\ndimension = 2\n[sweep]\nN = [8]\np_tilde = [0.1]\n",
       "study.runs"},
      {"[study]\nruns = 2\n[scene]\ndimension = 2\n[sweep]\nN = []\np_tilde = [0.1]\n", "sweep.N"},
      {"[study]\nruns = 2\n[scene]\ndimension = 2\n[sweep]\nN = [9]\np_tilde = [0.1]\n", "N"},
      {"[study]\nruns = 2\n[scene]\ndimension = 2\nd_gamma = -1\n[sweep]\nN = [8]\n"
       "p_tilde = [0.1]\n",
       "d_gamma"},
      {"[study]\nruns = 2\n[sceen]\n[sweep]\nN = [8]\np_tilde = [0.1]\n", "sceen"},
  }};
  for (const auto& [text, key] : cases) {
    try {
      study::parse_study(text, "bad.toml");
      ADD_FAILURE() << "accepted:\n" << text;
    } catch (const study::StudyError& e) {
      EXPECT_THAT(e.what(), HasSubstr(key)) << text;
      EXPECT_THAT(e.what(), HasSubstr("bad.toml")) << text;
    }
  }
}

TEST_F(StudyTest, ShardsCoverEveryRunExactlyOnce) {
  std::vector<study::ManifestEntry> all(37);
  for (std::size_t i = 0; i < all.size(); ++i) all[i].index = i;
  for (std::size_t shards = 1; shards <= 40; ++shards) {
    std::vector<int> seen(all.size(), 0);
    for (std::size_t s = 0; s < shards; ++s) {
      for (const auto& e : study::shard_of(all, s, shards)) ++seen[e.index];
    }
    for (std::size_t i = 0; i < all.size(); ++i) EXPECT_EQ(seen[i], 1) << shards << " " << i;
  }
}

TEST_F(StudyTest, WorkspaceRefusesRunsMadeWithOtherSettings) {
  const auto spec = study::parse_study(kTinyStudy, "tiny.toml");
  const fs::path ws = dir_ / "ws";
  const auto entries = study::prepare_workspace(spec, ws);
  EXPECT_EQ(study::read_manifest(ws / "manifest.tsv").size(), entries.size());
  EXPECT_NO_THROW(study::prepare_workspace(spec, ws)) << "the same study again is fine";
  std::string changed = kTinyStudy;
  changed.replace(changed.find("d_gamma = 1e-3"), 14, "d_gamma = 2e-3");
  changed.replace(changed.find("gamma_max = 0.05"), 16, "gamma_max = 0.06");
  try {
    study::prepare_workspace(study::parse_study(changed, "changed.toml"), ws);
    ADD_FAILURE() << "a workspace of other settings was accepted";
  } catch (const study::StudyError& e) {
    EXPECT_THAT(e.what(), HasSubstr("different settings"));
    EXPECT_THAT(e.what(), HasSubstr("runs/d2/"));
  }
}

TEST_F(StudyTest, ClaimsExcludeAndDieWithTheirProcess) {
  const fs::path run = dir_ / "runs" / "a.h5";
  {
    auto first = study::RunClaim::try_claim(run);
    ASSERT_TRUE(first.has_value());
    EXPECT_FALSE(study::RunClaim::try_claim(run).has_value());
  }
  EXPECT_TRUE(study::RunClaim::try_claim(run).has_value()) << "released on destruction";
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  if (child == 0) {
    auto held = study::RunClaim::try_claim(run);
    const char c = held ? '1' : '0';
    (void)!::write(ready[1], &c, 1);
    pause();
    _exit(0);
  }
  char c = 0;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  ASSERT_EQ(c, '1');
  EXPECT_FALSE(study::RunClaim::try_claim(run).has_value()) << "held by the child";
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  EXPECT_TRUE(study::RunClaim::try_claim(run).has_value()) << "a killed holder releases";
}

// Two runners on one workspace: every run is simulated exactly once, all complete.
TEST_F(StudyTest, ConcurrentRunnersNeverRunARunTwice) {
  const fs::path study_file = write("tiny.toml", kTinyStudy);
  const fs::path ws = dir_ / "ws";
  study::prepare_workspace(study::load_study(study_file), ws);
  const std::string cmd =
      "simulate --manifest " + (ws / "manifest.tsv").string() + " --claim --quiet";
  std::string out_a;
  std::string out_b;
  std::thread a([&] { out_a = run_cli(cmd); });
  std::thread b([&] { out_b = run_cli(cmd); });
  a.join();
  b.join();
  std::multiset<int> done;
  for (const std::string* out : {&out_a, &out_b}) {
    std::istringstream lines(*out);
    std::string word;
    int index = 0;
    double seconds = 0;
    std::string line;
    while (std::getline(lines, line)) {
      std::istringstream l(line);
      if (l >> word >> index && word == "done") {
        l >> seconds;
        done.insert(index);
      }
    }
  }
  const auto entries = study::read_manifest(ws / "manifest.tsv");
  EXPECT_EQ(done.size(), entries.size()) << out_a << "\n---\n" << out_b;
  for (const auto& e : entries) {
    EXPECT_EQ(done.count(static_cast<int>(e.index)), 1u) << "run " << e.index;
    EXPECT_TRUE(sim::io::RunFileReader::open(ws / e.run_file).complete());
  }
}

// SIGKILL the whole study mid-way; a re-run completes it without redoing complete runs, and
// the runs equal those of an uninterrupted study bit for bit.
TEST_F(StudyTest, KilledStudyResumesWithoutLossOrRepetition) {
  std::string text = kTinyStudy;
  text.replace(text.find("gamma_max = 0.05"), 16, "gamma_max = 0.5");
  const fs::path study_file = write("tiny.toml", text);
  const fs::path clean = dir_ / "clean";
  const fs::path killed = dir_ / "killed";
  run_cli("study " + study_file.string() + " --out " + clean.string() +
          " -j 2 --no-analysis --quiet");
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    execl(YS_BINARY, YS_BINARY, "study", study_file.c_str(), "--out", killed.c_str(), "-j", "2",
          "--no-analysis", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  setpgid(pid, pid);
  const auto entries = study::read_manifest(clean / "manifest.tsv");
  // Wait until some runs are complete, then kill everything at once.
  auto complete_count = [&] {
    int n = 0;
    for (const auto& e : entries) {
      try {
        n += fs::exists(killed / e.run_file) &&
             sim::io::RunFileReader::open(killed / e.run_file).complete();
      } catch (const std::exception&) {
      }
    }
    return n;
  };
  for (int i = 0; i < 2000 && complete_count() < 3; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  kill(-pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  const int before = complete_count();
  ASSERT_GE(before, 3);
  ASSERT_LT(before, static_cast<int>(entries.size())) << "killed too late to test anything";
  std::map<std::string, fs::file_time_type> stamps;
  for (const auto& e : entries) {
    // A runner killed while creating a file can leave one without an HDF5 signature yet.
    try {
      if (fs::exists(killed / e.run_file) &&
          sim::io::RunFileReader::open(killed / e.run_file).complete()) {
        stamps[e.run_file] = fs::last_write_time(killed / e.run_file);
      }
    } catch (const std::exception&) {
    }
  }
  run_cli("study " + study_file.string() + " --out " + killed.string() +
          " -j 2 --no-analysis --quiet");
  for (const auto& e : entries) {
    const auto a = sim::io::RunFileReader::open(clean / e.run_file);
    const auto b = sim::io::RunFileReader::open(killed / e.run_file);
    ASSERT_TRUE(b.complete()) << e.run_file;
    for (const auto& s : a.header().series) {
      EXPECT_EQ(a.read(s.name), b.read(s.name)) << e.run_file << " " << s.name;
    }
    if (stamps.count(e.run_file)) {
      EXPECT_EQ(stamps[e.run_file], fs::last_write_time(killed / e.run_file))
          << e.run_file << " was complete and must not be touched again";
    }
  }
}

}  // namespace
